"""crane_env: the hydraulic truck crane of "Tip-over responses of hydraulic mobile cranes" as a
simulator (:mod:`crane_env.physics`) and Gymnasium environments (``CraneLift-v0``,
``CraneRecover-v0``, registered on import)."""

__version__ = "0.1.0"


def register_envs() -> None:
    from crane_env.envs import register_envs as _register

    _register()


try:  # registering needs gymnasium; the physics core does not
    register_envs()
except ImportError:  # pragma: no cover
    pass

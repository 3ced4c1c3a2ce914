"""crane_env: the hydraulic truck crane of "Tip-over responses of hydraulic mobile cranes" as a
simulator (:mod:`crane_env.physics`) and Gymnasium environments (``CraneLift-v0``,
``CraneRecover-v0``, registered on import)."""

__version__ = "0.1.0"


def register_envs() -> None:
    from crane_env.envs import register_envs as _register

    _register()


# registering needs gymnasium; the physics core (crane_env.physics) does not, and with
# CRANE_ENV_NO_REGISTER=1 importing it pulls in neither gymnasium nor matplotlib
if __import__("os").environ.get("CRANE_ENV_NO_REGISTER") != "1":
    try:
        register_envs()
    except ImportError:  # pragma: no cover - gymnasium missing
        pass

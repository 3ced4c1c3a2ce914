"""crane_env: the hydraulic truck crane of "Tip-over responses of hydraulic mobile cranes" as a
simulator (:mod:`crane_env.physics`) and Gymnasium environments."""

__version__ = "0.1.0"

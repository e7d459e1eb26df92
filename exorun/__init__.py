"""exorun: config-driven experiment runner for user-intent-driven hip-exoskeleton personalization."""

__version__ = "0.1.0"
__all__ = ["__version__"]

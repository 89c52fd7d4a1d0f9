"""Model files shipped with rattle."""
from pathlib import Path

MODELS_DIR = Path(__file__).parent


def builtin(name):
    """Path of a built-in model file by name (without .yaml)."""
    return MODELS_DIR / f"{name}.yaml"

"""Where the MJCF model lives and how to load it: a re-export of ``sims.plant.loader``, its home."""

from sims.plant.loader import MODEL_PATH, ModelLoadError, load_model

__all__ = ["MODEL_PATH", "ModelLoadError", "load_model"]

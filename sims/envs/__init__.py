"""Environments over the same plant and loop: a dm_env (``dm``) and a Gymnasium env (``gym``)."""

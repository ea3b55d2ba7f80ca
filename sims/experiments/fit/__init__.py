"""Can any reading of the paper give its Tables 8-10? A search over the choices its text leaves open.

``space``: the declared dimensions (what each interprets in the paper, its plausible values, today's value) and
how a point of them becomes the four cases' flights; ``objective``: the distance of a reading's four flights to
Tables 8-10; ``study``: the Optuna study over the space (``python -m sims.reproduce fit``); ``page``: the page
``docs/reproduction-fit.md`` generated from a study (``python -m sims.reproduce fit-report``).
"""

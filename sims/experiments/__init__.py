"""Monte Carlo campaigns: scenarios, runs, their execution, storage, statistics and figures."""

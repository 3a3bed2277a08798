"""The rodpump HTTP service (FastAPI): wells registry, jobs, simulations, metrics."""

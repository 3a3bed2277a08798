"""RQ workers: the slow work (simulation, training, production-rate inversion)."""

"""Champions studied: replayed, perturbed, their wingbeat measured; and the benchmark."""

"""The personalization track: a new wearer, a few trials with them, the gait scored after each
(:mod:`~exo_hri_bench.personalize.protocol`), human-in-the-loop optimizers and references
(:mod:`~exo_hri_bench.personalize.algorithms`), and the track over held-out wearers and seeds
(:mod:`~exo_hri_bench.personalize.track`)."""

"""The interactive genetic algorithm (paper section 5): the genome space, settings, the tournament,
the operators, how a run drives them, votes, and the simulated rater. Pure numpy: no GL, no files."""

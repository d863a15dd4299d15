"""Analysis of recorded casts (numpy only): the paper's claims as measurable features."""

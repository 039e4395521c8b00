"""Study layer: maps discrete to continuum constants and compares the two models."""

"""Studies: compute and return data (cases, sweep, audit, bench); nothing is written here."""

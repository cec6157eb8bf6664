"""A solved case and what is read from it: the solution's arrays and files, KPIs, validity warnings."""

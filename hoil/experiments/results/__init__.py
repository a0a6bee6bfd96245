"""Results of many run folders: reading them back (collect.py), tables (tables.py),
figures (figures.py) and a sweep's report (report.py)."""

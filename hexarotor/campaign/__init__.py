"""Campaigns: the campaign file (file.py, loaded and checked by load.py), its runs as scenarios (runs.py), shards
flown locally or on Dask (shards.py), statistics and the report (statistics.py, report.py), and one fault flown
many times (survival.py)."""

"""The `hexarotor` command: main.py (run, compare, survival, model, list, bench) and campaign.py (campaign)."""

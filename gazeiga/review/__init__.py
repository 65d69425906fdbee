"""The review pipeline over a run directory: journal, state, layout, the run (ingest, advance),
creating a run, rendering its rounds, status and export."""

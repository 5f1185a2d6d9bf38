"""The analysis layer: figures, statistics, the claims report, replays, adaptation ranges, probes
and renders, all read from the cache (nothing here trains a run)."""

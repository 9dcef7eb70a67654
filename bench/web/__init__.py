"""Benchmark: the study app's reliability at issue 14's scale, each part bounded in count and time.

Five measurements against a real server process (uvicorn) over loopback (``--parts``):

- **malformed**: ``--malformed`` bad socket messages (every tenth a foreign, revoked or malformed
  token) and as many bad HTTP requests; server errors (5xx or close code 1011), rows written,
  ``PRAGMA integrity_check``;
- **kill**: ``--kills`` times (within ``--kill-budget`` s), a server at time scale 40 is killed with
  SIGKILL while a bot is at a random tick of a trial and restarted on the same database; two bots at
  a time take participants from a pool; after each kill the integrity check, and every trial
  committed before it must be there unchanged; at the end none twice, every complete participant 16;
- **load**: ``--bots`` synthetic participants at real time (10 Hz) for ``--seconds``; per tick, how
  late it reaches the bot compared with its schedule (the trial's first tick + k x 100 ms), and any
  tick number missing from a trial (dropped);
- **capacity**: the load run with more and more bots (``--bots``, + ``--capacity-step``, ... up to
  ``--capacity-most``) until p99 passes 50 ms: the most held below it.
- **export**: the load run on a database ``--export-prefill`` bots have filled, with ``GET /api/export``
  asked back to back in its second half: tick lateness before and during the exports, in one run (its own
  section of BENCHMARKS.md, ``web_export``).

Run: ``.venv/bin/python -m bench.bench_web [--parts malformed,kill,load,capacity,export] [--kills 100]``
(``python -m bench.web`` is the same); ``--print`` prints the section instead of writing BENCHMARKS.md;
``--json FILE`` keeps the figures.

The modules: :mod:`bench.web.harness` (the server process, the real-time bots that time its ticks, the
lateness percentiles), one per part (:mod:`~bench.web.load` with capacity, :mod:`~bench.web.kill`,
:mod:`~bench.web.malformed`, :mod:`~bench.web.export`), :mod:`~bench.web.report` (the BENCHMARKS.md
sections' text) and :mod:`~bench.web.cli` (the options, the parts in turn, the record).
"""

"""Study protocols: the same code runs simulated people and real people (through the teacher interface).

- :mod:`~mindmeld_lfd.study.calibration`: the MIND MELD calibration protocol (4 practice + 12
  calibration tasks, each a replayed robot rollout labelled tick by tick, committed to the store).
- :mod:`~mindmeld_lfd.study.mindmeld_study`: the MIND MELD study (calibration group, MIND MELD, test
  participants through BC, DAgger and MIND MELD-DAgger in counterbalanced order, oracle-DAgger);
  :mod:`~mindmeld_lfd.study.study_config` its settings, :mod:`~mindmeld_lfd.study.study_setup` the study in the
  store and MIND MELD fitted on the calibration group, :mod:`~mindmeld_lfd.study.trial_records` its trials.
- :mod:`~mindmeld_lfd.study.counterbalance`: all orders of the conditions, balanced over participants.
- :mod:`~mindmeld_lfd.study.teachers`: the simulated participants (built-in population or a teacher factory).
- :mod:`~mindmeld_lfd.study.runner`: participants over local processes, one progress bar, resumable.
- :mod:`~mindmeld_lfd.study.summary`: goal count, last-iteration goal rate and final distance per condition.
- :mod:`~mindmeld_lfd.study.reciprocal_study`: the simulated Reciprocal MIND MELD study (learning teachers, three
  conditions, four rounds; in memory); :mod:`~mindmeld_lfd.study.reciprocal_runner` runs it into the store;
  :mod:`~mindmeld_lfd.study.reciprocal_power` replicates it to find the design's power.
- :mod:`~mindmeld_lfd.study.reciprocal_person`: the Reciprocal protocol for a person in the study app.
"""

"""The file readers: everything that turns a file (or a ``--set``) into the package's data.

One layer, above the data it builds (:class:`~apf_mj.scenario.Scenario`,
:class:`~apf_mj.sweep.file.Sweep`, :class:`~apf_mj.paths.Path3`, the settings) and below the
front ends that call it (the CLI, :mod:`apf_mj.runs`):

* :mod:`.inputs`: bounded reads of any input file (a regular file, at most so many bytes);
* :mod:`.angles`: angle expressions of ``pi`` (``"-pi/1.7"``);
* :mod:`.documents`: TOML files (bounded, nested at most so deep), shipped names, ``--set``;
* :mod:`.tables`: the declarative schema: each table's keys (:class:`~.tables.Key`, as the
  obstacles declare their :class:`~apf_mj.obstacles.Param`), one checker for all of them;
* :mod:`.planner`: the ``[planner]`` and ``[simulation]`` tables, their planner-specific
  sub-tables (``[planner.ompl]``, ...) and the algorithm names;
* :mod:`.scenario`: scenario files (:func:`~.scenario.load_scenario`);
* :mod:`.sweep`: sweep files (:func:`~.sweep.load_sweep`).

Every bad input raises :class:`~apf_mj.errors.ScenarioError`, one line naming the file, the key
and what was expected. This package's ``__init__`` imports nothing, so that the data modules may
use its leaf modules (:mod:`.angles`, :mod:`.inputs`) without importing the readers.
"""

"""hapsmodel's HDF5 file formats: the scenario file and the result file.

* :mod:`hapsmodel.files.hdf5` - what every format shares: atomic writes, checked opening
  (kind, schema version), fingerprints and attribute helpers;
* :mod:`hapsmodel.files.scenario_schema` and :mod:`hapsmodel.files.scenario_file` - the
  scenario file;
* :mod:`hapsmodel.files.result_file`, :mod:`hapsmodel.files.history` and
  :mod:`hapsmodel.files.statecodec` - the result file with its generation history and
  checkpoints.

These modules know the layouts only; the domain types
(:class:`~hapsmodel.scenario.scenario.Scenario`, :class:`~hapsmodel.results.result.Result`) build
themselves from the fields they return.
"""

# smartbeam.report (plots, summary.json, report.md) with Debian's python3, numpy and matplotlib,
# imported from the build's copy of the package (BUILD/python, target smartbeam_python).
# report.metrics: the metric functions against closed forms (settling time, RMS, saturation, band).
# report.script:  `python3 -m smartbeam.report` run on synthetic run folders, one with a missing
#                 file, one with an empty file; every PNG, summary.json and report.md checked.
# report.subset:  any subset of runs (an open loop alone) and the bad command line.
# report.plots:   smartbeam.plots as a library: every figure function returns its Figure and
#                 leaves matplotlib's backend alone; make_plots writes and closes them.
foreach(suite IN ITEMS metrics:MetricTests script:ScriptTests subset:SubsetTests plots:PlotTests)
  string(REPLACE ":" ";" _pair ${suite})
  list(GET _pair 0 _name)
  list(GET _pair 1 _class)
  add_test(NAME report.${_name}
           COMMAND ${SMARTBEAM_PYTHON} ${CMAKE_CURRENT_SOURCE_DIR}/test_report.py ${CMAKE_BINARY_DIR}/python ${_class})
  set_tests_properties(report.${_name} PROPERTIES TIMEOUT 300 LABELS report)
endforeach()

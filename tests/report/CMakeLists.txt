# tools/report.py (plots, summary.json, report.md) with Debian's python3, numpy and matplotlib.
# report.metrics: the metric functions against closed forms (settling time, RMS, saturation, band).
# report.script:  the script run on synthetic run folders, one with a missing file, one with an
#                 empty file; every PNG, summary.json and report.md checked.
# report.subset:  any subset of runs (an open loop alone) and the bad command line.
set(REPORT_PY ${PROJECT_SOURCE_DIR}/tools/report.py)
foreach(suite IN ITEMS metrics:MetricTests script:ScriptTests subset:SubsetTests)
  string(REPLACE ":" ";" _pair ${suite})
  list(GET _pair 0 _name)
  list(GET _pair 1 _class)
  add_test(NAME report.${_name}
           COMMAND /usr/bin/python3 ${CMAKE_CURRENT_SOURCE_DIR}/test_report.py ${REPORT_PY} ${_class})
  set_tests_properties(report.${_name} PROPERTIES TIMEOUT 300 LABELS report)
endforeach()

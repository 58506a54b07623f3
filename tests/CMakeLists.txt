# One folder per part; every test carries its part as a ctest label (ctest -L plant), beside the
# cross-cutting labels (faults, report).
add_subdirectory(beamgen)
add_subdirectory(arch)
# the closed loop in one process (tools/cloop): its targets exist when the controller and the plant are built
add_subdirectory(cloop)
add_subdirectory(study)
foreach(part IN ITEMS controller plant lcmtypes wire report python spy demo faults fuzz install)
  if((part IN_LIST SMARTBEAM_PARTS OR part MATCHES "lcmtypes|wire|report|python|spy|demo|faults|fuzz|install") AND EXISTS ${CMAKE_CURRENT_SOURCE_DIR}/${part}/CMakeLists.txt)
    add_subdirectory(${part})
  endif()
endforeach()
# a directory's LABELS reach the subdirectories made after it is set only: set them on each one
function(smartbeam_test_label dir label)
  set_property(DIRECTORY ${dir} APPEND PROPERTY LABELS ${label})
  get_property(subdirs DIRECTORY ${dir} PROPERTY SUBDIRECTORIES)
  foreach(d IN LISTS subdirs)
    smartbeam_test_label(${d} ${label})
  endforeach()
endfunction()
foreach(part IN ITEMS beamgen controller plant wire report python spy demo faults fuzz install)
  if(EXISTS ${CMAKE_CURRENT_SOURCE_DIR}/${part}/CMakeLists.txt AND (part STREQUAL "beamgen" OR TARGET smartbeam_lcmtypes))
    smartbeam_test_label(${part} ${part})
  endif()
endforeach()
# the wire layer's own tests (tests/lcmtypes) are named and labelled wire.*, as the bus's
if(TARGET smartbeam_lcmtypes)
  smartbeam_test_label(lcmtypes wire)
endif()

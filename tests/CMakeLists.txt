# One folder per part; every test carries its part as a ctest label (ctest -L plant), beside the
# cross-cutting labels (faults, report).
add_subdirectory(beamgen)
add_subdirectory(arch)
foreach(part IN ITEMS controller plant wire report python spy demo faults fuzz install)
  if((part IN_LIST SMARTBEAM_PARTS OR part MATCHES "wire|report|python|spy|demo|faults|fuzz|install") AND EXISTS ${CMAKE_CURRENT_SOURCE_DIR}/${part}/CMakeLists.txt)
    add_subdirectory(${part})
  endif()
endforeach()
foreach(part IN ITEMS beamgen controller plant wire report python spy demo faults fuzz install)
  if(EXISTS ${CMAKE_CURRENT_SOURCE_DIR}/${part}/CMakeLists.txt AND (part STREQUAL "beamgen" OR TARGET smartbeam_lcmtypes))
    set_property(DIRECTORY ${part} APPEND PROPERTY LABELS ${part})
  endif()
endforeach()

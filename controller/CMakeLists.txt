# Controller: the law (law/: the MROF-DSMC step and its gain table, no I/O) and the service
# (service/: beamctl, its I/O thread and supervisor). See README.md in this folder.
add_subdirectory(law)
add_subdirectory(service)

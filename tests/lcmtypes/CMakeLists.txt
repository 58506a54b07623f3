# The wire layer's tests (lcmtypes/): its transport. Labelled wire, with tests/wire (the bus end to end).
add_subdirectory(transport)

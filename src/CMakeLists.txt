# One static library per module, in dependency order. Still to come:
# breakage/ (and boundary/ sources: plane walls are header-only).
add_subdirectory(core)
add_subdirectory(geometry)
add_subdirectory(io)
add_subdirectory(state)
add_subdirectory(contact)
add_subdirectory(engine)
add_subdirectory(analysis)
add_subdirectory(packing)
add_subdirectory(experiment)
add_subdirectory(cli)

# One static library per module; the engine modules will join here
# (state/, contact/, boundary/, breakage/, engine/, experiment/).
add_subdirectory(core)
add_subdirectory(io)
add_subdirectory(analysis)
add_subdirectory(packing)
add_subdirectory(cli)

# CLI tests run the real `crushdem` binary (path passed as CRUSHDEM_EXE).
foreach(t test_cli_apollonian test_cli_analyze test_cli_report test_cli_run)
  crushdem_add_test(${t} SOURCES ${t}.cpp cli_test_util.cpp LIBS crushdem_core)
  target_compile_definitions(${t} PRIVATE CRUSHDEM_EXE="$<TARGET_FILE:crushdem>")
  add_dependencies(${t} crushdem)
endforeach()

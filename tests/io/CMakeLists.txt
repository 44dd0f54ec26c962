crushdem_add_test(test_io SOURCES test_atomic_file.cpp LIBS crushdem_io)
crushdem_add_test(test_csv SOURCES test_csv.cpp LIBS crushdem_io)
crushdem_add_test(test_vtu SOURCES test_vtu.cpp LIBS crushdem_io)

imptrack_add_test(test_fixed.cpp LABEL unit LIBS imptrack::firmware)
imptrack_add_test(test_controller.cpp LABEL unit LIBS imptrack::firmware)
imptrack_add_test(test_controller_reference.cpp LABEL unit LIBS imptrack::firmware imptrack::model)
imptrack_add_test(test_controller_fixed.cpp LABEL unit LIBS imptrack::firmware imptrack::model)
imptrack_add_test(test_closed_loop.cpp LABEL unit LIBS imptrack::firmware imptrack::model)
imptrack_add_test(test_model.cpp LABEL unit LIBS imptrack::model)
imptrack_add_test(test_protocol.cpp LABEL unit LIBS imptrack::firmware)
target_compile_definitions(test_protocol PRIVATE
  IMPTRACK_DBC_PATH="${PROJECT_SOURCE_DIR}/firmware/protocol/imptrack.dbc")

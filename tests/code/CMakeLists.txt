# code.long_functions: no function in common/ or tools/ is over 80 lines unless a `// long: <reason>`
# comment above it says why (scripts/long-functions.py, a brace-matching scan).
find_package(Python3 REQUIRED COMPONENTS Interpreter)
add_test(NAME code.long_functions
         COMMAND ${Python3_EXECUTABLE} ${PROJECT_SOURCE_DIR}/scripts/long-functions.py --check --max 80
                 --root ${PROJECT_SOURCE_DIR} common tools)
# The scanner itself, on sources whose function lengths are known.
add_test(NAME code.long_functions_scanner
         COMMAND ${Python3_EXECUTABLE} ${CMAKE_CURRENT_SOURCE_DIR}/test_long_functions.py
                 ${PROJECT_SOURCE_DIR}/scripts/long-functions.py)

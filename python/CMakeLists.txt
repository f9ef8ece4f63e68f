# The Python module `cannula` (pybind11): cannula/_cannula (compiled) plus the pure-Python files
# of python/cannula/, laid out in ${PROJECT_BINARY_DIR}/python/cannula so that
# PYTHONPATH=build/python imports it from the build tree; `cmake --install` puts the package in
# <prefix>/lib/python3/dist-packages/cannula (CANNULA_PYTHON_INSTALL_DIR).
set(CANNULA_PYTHON_DIR ${PROJECT_BINARY_DIR}/python/cannula)
# NO_EXTRAS: no link-time optimisation (a long serial link on two cores for no measured gain).
pybind11_add_module(cannula_python MODULE NO_EXTRAS src/module.cpp ${PROJECT_SOURCE_DIR}/src/cli/failure_json.cpp)
target_include_directories(cannula_python PRIVATE ${PROJECT_SOURCE_DIR}/src/cli)
target_link_libraries(cannula_python PRIVATE cannula_design cannula_calibration cannula_planning cannula_environment cannula_io
  cannula_kinematics nlohmann_json::nlohmann_json)
# lib/python3/dist-packages: where Debian's python3 looks under /usr and /usr/local.
set(CANNULA_PYTHON_INSTALL_DIR lib/python3/dist-packages CACHE STRING
  "where cmake --install puts the Python package cannula (relative to the prefix)")
set(CANNULA_PYTHON_INSTALL_DIR ${CANNULA_PYTHON_INSTALL_DIR} PARENT_SCOPE)
# Installed, the module finds the cannula libraries through a relative RPATH.
file(RELATIVE_PATH cannula_python_to_libdir /prefix/${CANNULA_PYTHON_INSTALL_DIR}/cannula
  /prefix/${CMAKE_INSTALL_LIBDIR})
set_target_properties(cannula_python PROPERTIES OUTPUT_NAME _cannula
  LIBRARY_OUTPUT_DIRECTORY ${CANNULA_PYTHON_DIR}
  INSTALL_RPATH "$ORIGIN/${cannula_python_to_libdir}")

file(GLOB CANNULA_PYTHON_SOURCES CONFIGURE_DEPENDS ${CMAKE_CURRENT_SOURCE_DIR}/cannula/*.py)
set(copied)
foreach(src ${CANNULA_PYTHON_SOURCES})
  get_filename_component(name ${src} NAME)
  add_custom_command(OUTPUT ${CANNULA_PYTHON_DIR}/${name}
    COMMAND ${CMAKE_COMMAND} -E copy_if_different ${src} ${CANNULA_PYTHON_DIR}/${name}
    DEPENDS ${src} COMMENT "python/cannula/${name}")
  list(APPEND copied ${CANNULA_PYTHON_DIR}/${name})
endforeach()
add_custom_target(cannula_python_files ALL DEPENDS ${copied})
add_dependencies(cannula_python cannula_python_files)

install(TARGETS cannula_python LIBRARY DESTINATION ${CANNULA_PYTHON_INSTALL_DIR}/cannula)
install(FILES ${CANNULA_PYTHON_SOURCES} DESTINATION ${CANNULA_PYTHON_INSTALL_DIR}/cannula)

if(CANNULA_BUILD_TESTS)
  execute_process(COMMAND ${Python3_EXECUTABLE} -c "import pytest"
    RESULT_VARIABLE cannula_pytest_rc OUTPUT_QUIET ERROR_QUIET)
  if(cannula_pytest_rc EQUAL 0)
    add_test(NAME python_tests
      COMMAND ${Python3_EXECUTABLE} -m pytest -q -p no:cacheprovider ${CMAKE_CURRENT_SOURCE_DIR}/tests
      WORKING_DIRECTORY ${PROJECT_SOURCE_DIR})
    set_tests_properties(python_tests PROPERTIES
      ENVIRONMENT "PYTHONPATH=${PROJECT_BINARY_DIR}/python;CANNULA_CLI=$<TARGET_FILE:cannula>;CANNULA_SOURCE_DIR=${PROJECT_SOURCE_DIR}"
      TIMEOUT 900)
  else()
    message(STATUS "python3-pytest not found: the test python_tests is not defined")
  endif()
endif()

# Installs the build tree into a scratch prefix, then configures, builds and runs the downstream
# project's programs against it (tests/downstream/CMakeLists.txt). Fails on any error.
file(REMOVE_RECURSE "${WORK_DIR}")
file(MAKE_DIRECTORY "${WORK_DIR}")
function(run)
  execute_process(COMMAND ${ARGN} RESULT_VARIABLE rc OUTPUT_VARIABLE out ERROR_VARIABLE err)
  if(NOT rc EQUAL 0)
    message(FATAL_ERROR "command failed (${rc}): ${ARGN}\n${out}\n${err}")
  endif()
  message(STATUS "${out}")
endfunction()
run(${CMAKE_COMMAND} --install "${BINARY_DIR}" --prefix "${WORK_DIR}/prefix")
run(${CMAKE_COMMAND} -S "${SOURCE_DIR}/tests/downstream" -B "${WORK_DIR}/build" -G Ninja
    -DCMAKE_PREFIX_PATH=${WORK_DIR}/prefix -DCMAKE_BUILD_TYPE=Release)
run(${CMAKE_COMMAND} --build "${WORK_DIR}/build")
foreach(program kinematics_arc environment_scene planning_query)
  run("${WORK_DIR}/build/${program}")
endforeach()

# The installed Python package imports from the prefix alone and loads a shipped robot.
if(PYTHON AND EXISTS "${WORK_DIR}/prefix/${PYTHON_DIR}/cannula/__init__.py")
  run(${CMAKE_COMMAND} -E env "PYTHONPATH=${WORK_DIR}/prefix/${PYTHON_DIR}"
      ${PYTHON} -c "import cannula, sys; r = cannula.load_robot(sys.argv[1]); f = r.forward_kinematics(*r.mid_configuration()); assert f.ok and cannula.__file__.startswith(sys.argv[2]); print('python', f.status)"
      "${SOURCE_DIR}/environments/robots/three_tube.yaml" "${WORK_DIR}/prefix")
elseif(PYTHON)
  message(FATAL_ERROR "the Python package was not installed in ${WORK_DIR}/prefix/${PYTHON_DIR}")
endif()

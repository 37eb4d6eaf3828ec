include(GoogleTest)
# tests/common: helpers every test area shares (common/temp_dir.h).
include_directories(${CMAKE_CURRENT_SOURCE_DIR})
# One test binary per area, so a broken area does not stop the others from building.
# The tree mirrors compute/ and the service: tests/<area> tests <area>; common/ is shared.
file(GLOB_RECURSE LAOF_NN_TEST_SOURCES CONFIGURE_DEPENDS ${CMAKE_CURRENT_SOURCE_DIR}/nn/*.cpp)
add_executable(laof_nn_tests ${LAOF_NN_TEST_SOURCES} ${CMAKE_CURRENT_SOURCE_DIR}/common/gradcheck.cpp)
target_link_libraries(laof_nn_tests PRIVATE laof_compute GTest::gtest GTest::gtest_main)
gtest_discover_tests(laof_nn_tests DISCOVERY_TIMEOUT 60 PROPERTIES TIMEOUT 600)

foreach(area envs data flow methods jobs features service fuzz security client io)
  add_subdirectory(${area})
endforeach()

# deploy/soak.sh briefly, with every fault kind (worker kills, a coordinator kill, floods of
# malformed samples, SIGSTOPped workers, dropped assignments, dispatch failures) and a fixed
# seed: every job must end with the undisturbed run's SHA-256 and every fault kind must have
# happened. Domains 230 and 225 are outside the cluster (120-219) and security (20-99) tests'
# domains.
add_test(NAME soak.short
         COMMAND bash ${CMAKE_SOURCE_DIR}/deploy/soak.sh --duration 60 --steps 100 --seed 3
                 --domain 230 --worker-timeout 3 --fail-send-every 61 --build ${CMAKE_BINARY_DIR})
set_tests_properties(soak.short PROPERTIES TIMEOUT 120 RUN_SERIAL TRUE LABELS soak)
# The same with the sharded reduction (issue 14): killed, stopped and restarted range owners
# and a killed coordinator roll jobs back to their last checkpoint; the bits must not change.
add_test(NAME soak.short.ranges
         COMMAND bash ${CMAKE_SOURCE_DIR}/deploy/soak.sh --duration 60 --steps 100 --seed 4
                 --domain 225 --worker-timeout 3 --fail-send-every 61 --set reduce_ranges=3
                 --build ${CMAKE_BINARY_DIR})
set_tests_properties(soak.short.ranges PROPERTIES TIMEOUT 150 RUN_SERIAL TRUE LABELS soak)

# The README's main command, shrunk to a smoke run of every part (service, dataset and flow
# jobs, distributed stage 1, probes, stages 2-3, report).
add_test(NAME demo.quick COMMAND laof demo --quick --out ${CMAKE_CURRENT_BINARY_DIR}/demo-quick)
set_tests_properties(demo.quick PROPERTIES TIMEOUT 400 RUN_SERIAL TRUE LABELS demo)
# The reproduction script end to end on a tiny task (data, flow, three methods, the table).
add_test(NAME experiments.smoke
         COMMAND sh -c "rm -rf '${CMAKE_CURRENT_BINARY_DIR}/repro-smoke' && bash '${CMAKE_SOURCE_DIR}/deploy/experiments/reproduce.sh' --smoke --jobs 2 --laof '$<TARGET_FILE:laof>' --out '${CMAKE_CURRENT_BINARY_DIR}/repro-smoke' && test -s '${CMAKE_CURRENT_BINARY_DIR}/repro-smoke/table.md'")
set_tests_properties(experiments.smoke PROPERTIES TIMEOUT 300 LABELS demo)
# The distractor sweep end to end (two counts, the ceiling and LAPO, the table and the plot).
add_test(NAME experiments.sweep_smoke
         COMMAND sh -c "rm -rf '${CMAKE_CURRENT_BINARY_DIR}/sweep-smoke' && bash '${CMAKE_SOURCE_DIR}/deploy/experiments/distractor-sweep.sh' --smoke --methods 'supervised lapo' --jobs 2 --laof '$<TARGET_FILE:laof>' --out '${CMAKE_CURRENT_BINARY_DIR}/sweep-smoke' && grep -q '^| 2 | supervised (ceiling) | 1 |' '${CMAKE_CURRENT_BINARY_DIR}/sweep-smoke/curve.md' && grep -q '^| 0 | lapo | 1 |' '${CMAKE_CURRENT_BINARY_DIR}/sweep-smoke/curve.md' && test -s '${CMAKE_CURRENT_BINARY_DIR}/sweep-smoke/curve.png'")
set_tests_properties(experiments.sweep_smoke PROPERTIES TIMEOUT 300 LABELS demo)
# A spec error names the spec file (and the process fails before creating anything).
add_test(NAME cli.train_error_names_the_spec
         COMMAND laof train ${CMAKE_CURRENT_SOURCE_DIR}/specs/bad-steps.textproto
                 --out ${CMAKE_CURRENT_BINARY_DIR}/bad-steps)
set_tests_properties(cli.train_error_names_the_spec PROPERTIES
                     PASS_REGULAR_EXPRESSION "laof: error: [^\n]*bad-steps.textproto: steps must be in")
# A spec without a name runs in runs/<file stem>-<method> when the method is overridden, so
# two methods of one nameless spec do not share a run directory.
add_test(NAME cli.train_names_a_nameless_spec_after_its_file
         COMMAND sh -c "d='${CMAKE_CURRENT_BINARY_DIR}/nameless' && rm -rf \"$d\" && mkdir -p \"$d\" && cd \"$d\" && '$<TARGET_FILE:laof>' train '${CMAKE_CURRENT_SOURCE_DIR}/specs/nameless-tiny.textproto' model.method=lapo --quiet && test -d runs/nameless-tiny-lapo && test ! -e runs/nameless-tiny")
set_tests_properties(cli.train_names_a_nameless_spec_after_its_file PROPERTIES TIMEOUT 120)

# libFuzzer targets for the file loaders (configure with -DTENSEGRITY_BUILD_FUZZERS=ON and clang;
# scripts/fuzz.sh does it in build-fuzz/). Contract under test: for any input a loader returns a
# valid result or throws std::invalid_argument / std::runtime_error; anything else escaping, a
# crash, a hang, a leak or undefined behaviour is a finding. Add -DTENSEGRITY_SANITIZE=
# "address;undefined" so memory errors and UB are caught, not only crashes.
foreach(target fuzz_ntrt_yaml fuzz_ntrt_fields fuzz_model_json fuzz_forces_json)
  add_executable(${target} ${target}.cc)
  target_link_libraries(${target} PRIVATE Tensegrity::formfind)
  target_compile_options(${target} PRIVATE -fsanitize=fuzzer)
  target_link_options(${target} PRIVATE -fsanitize=fuzzer)
endforeach()

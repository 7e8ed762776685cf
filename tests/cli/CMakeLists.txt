# End-to-end tests of the `tensegrity` program: each case runs it and checks the exit status,
# the message and the files (cli_test.sh <binary> <case>).
set(cli_cases
  SolveZeroForcesWritesExpandedOctahedron
  SolveWithPaperRodConstraintConverges
  SolveReadsForcesFileAndSearchResult
  SearchWritesResultWithGenerations
  SearchIsIdenticalOnOneAndTwoThreads
  ReproduceWritesTableResultsAndFigures
  RefusesForcesOfWrongLengthWithoutTouchingOutput
  RefusesNonFiniteForceNamingTheCable
  RefusesUnknownStrategyListingValidOnes
  SearchRefusesAFromFileWithAMalformedNodeNamingTheKey
  RefusesUnknownSolver
  RefusesUnknownModelForm
  RefusesUnknownSubcommand
  RefusesNegativeNumbersWhereTheyMustBePositive
  RefusesHolesInTheStepChecksAndSeedsWithoutTouchingTheResult
  RefusesTetrahedronModelSayingRodsShareANode
  RefusesMalformedYamlNamingTheLine
  ReportsNonConvergenceInResultAndExitStatus
  ListsSolversAndStrategies
  InterruptedSearchWritesBestSoFarMarkedInterrupted
  InterruptedSearchResumedEqualsUninterruptedRun
  ResumeRefusesOtherSettingsWithoutTouchingOutput
  TimeLimitStopsSearchKeepingTheBestSoFar
  SolveWithStiffnessMassesMatchesUniformDrInFewerIterations
  SolveNewtonWarmStartRunsDrFirstAndReachesTheSameEquilibrium
  SolveWithGravityStandsOnItsFaceAndReportsReactions
  SearchFromPreviousResultRampsFromItsForcesAndShape
  SearchChecksTheStrokeAlongTheAnswersRampAndReportsItsExtremes
  GradientStrategyMinimisesRobustAndTippingObjectives
  AnswerFailingItsSampledCheckIsReplacedByTheBestCandidateThatPasses
  ResumedSearchChoosesTheSameStandInAnswerAsTheUninterruptedRun
  SearchChecksTheLandingOfEveryCandidateOnRequestAndThenFindsAStandingAnswer
  SearchChecksTheWeightlessLandingUnderTheRobotsMassesUnlessTurnedOff)
if(TARGET Tensegrity::simulate)
  list(APPEND cli_cases
    SimulateRefusesAPredictedFaceThatIsNotThreeNodeIndicesAndPlanSettingsWithoutAPlan
    SimulateTipsOverTheWeightlessScoresEdgeAndDrawsTheFigure
    SimulateWithoutMassesSimulatesThePapersRobotAsVerifyDynamicsAndSaysWhichMasses
    SearchVerifyDynamicsSimulatesTheAnswerAndSaysWhichPredictionsHold
    SearchVerifyDynamicsJudgesTheContactsByTheGivenPenetrationLimitAndRefusesBadOnes
    ExportMjcfWritesTendonsAndActuatorsAndRefusesOtherFormats)
endif()
foreach(case ${cli_cases})
  add_test(NAME Cli.${case}
           COMMAND bash ${CMAKE_CURRENT_SOURCE_DIR}/cli_test.sh $<TARGET_FILE:tensegrity> ${case}
                   ${CMAKE_CURRENT_SOURCE_DIR}/../data)
  set_tests_properties(Cli.${case} PROPERTIES TIMEOUT 300)
endforeach()

# step-library and plan (src/cli/locomotion_commands.cc).
set(locomotion_cases StepLibraryThenPlanWritesStepsWithMappedForces PlanToGoalAtStartIsEmpty
    PlanRefusesNonFiniteGoalWithoutWritingOutput)
if(TARGET Tensegrity::simulate)
  list(APPEND locomotion_cases SimulatePlanLandsEveryStepAndDrawsTheFigure
       SimulateRefusesBadPlanWithoutOverwritingOutput
       SimulatePlanJudgesTheContactsByTheGivenPenetrationLimit)
endif()
foreach(case ${locomotion_cases})
  add_test(NAME Cli.Locomotion.${case}
           COMMAND bash ${CMAKE_CURRENT_SOURCE_DIR}/locomotion_cli_test.sh $<TARGET_FILE:tensegrity>
                   ${case} ${PROJECT_SOURCE_DIR}/scripts/plot_plan.py)
  set_tests_properties(Cli.Locomotion.${case} PROPERTIES TIMEOUT 120)
endforeach()

<?xml version="1.0" encoding="UTF-8"?>
<fmiModelDescription
  fmiVersion="2.0"
  modelName="Fail"
  guid="{ctrlgraph-tests-fmi-Fail-1}"
  description="Fails on purpose: doStep, fmi2CompletedIntegratorStep and fmi2GetDerivatives return fmi2Error once time >= fail_time"
  generationTool="ctrlgraph tests/fmi"
  variableNamingConvention="structured"
  numberOfEventIndicators="0">
  <ModelExchange modelIdentifier="Fail" canGetAndSetFMUstate="true" canSerializeFMUstate="true" canNotUseMemoryManagementFunctions="true">
    <SourceFiles>
      <File name="Fail.c"/>
    </SourceFiles>
  </ModelExchange>
  <CoSimulation modelIdentifier="Fail" canHandleVariableCommunicationStepSize="true" canGetAndSetFMUstate="true" canSerializeFMUstate="true" canNotUseMemoryManagementFunctions="true">
    <SourceFiles>
      <File name="Fail.c"/>
    </SourceFiles>
  </CoSimulation>
  <UnitDefinitions>
    <Unit name="s">
      <BaseUnit s="1"/>
    </Unit>
  </UnitDefinitions>
  <LogCategories>
    <Category name="logEvents" description="Events and other information (only with logging on)"/>
    <Category name="logStatusError" description="Errors: invalid calls, invalid value references, failed checks"/>
  </LogCategories>
  <DefaultExperiment startTime="0" stopTime="1" tolerance="1e-06" stepSize="0.01"/>
  <ModelVariables>
    <!-- index 1 -->
    <ScalarVariable name="y" valueReference="0" description="y = time" causality="output" variability="continuous" initial="calculated">
      <Real unit="s"/>
    </ScalarVariable>
    <!-- index 2 -->
    <ScalarVariable name="fail_time" valueReference="1" description="time from which the FMU fails" causality="parameter" variability="fixed" initial="exact">
      <Real unit="s" start="0.5"/>
    </ScalarVariable>
  </ModelVariables>
  <ModelStructure>
    <Outputs>
      <Unknown index="1"/>
    </Outputs>
    <InitialUnknowns>
      <Unknown index="1"/>
    </InitialUnknowns>
  </ModelStructure>
</fmiModelDescription>

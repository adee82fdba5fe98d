<?xml version="1.0" encoding="UTF-8"?>
<fmiModelDescription
  fmiVersion="2.0"
  modelName="BouncingBall"
  guid="{ctrlgraph-tests-fmi-BouncingBall-1}"
  description="Bouncing ball: der(h) = v, der(v) = g; at h = 0 going down v := -e v; rests once the rebound speed is below 0.1 m/s"
  generationTool="ctrlgraph tests/fmi"
  variableNamingConvention="structured"
  numberOfEventIndicators="1">
  <ModelExchange modelIdentifier="BouncingBall" canGetAndSetFMUstate="true" canSerializeFMUstate="true" canNotUseMemoryManagementFunctions="true">
    <SourceFiles>
      <File name="BouncingBall.c"/>
    </SourceFiles>
  </ModelExchange>
  <CoSimulation modelIdentifier="BouncingBall" canHandleVariableCommunicationStepSize="true" canGetAndSetFMUstate="true" canSerializeFMUstate="true" canNotUseMemoryManagementFunctions="true">
    <SourceFiles>
      <File name="BouncingBall.c"/>
    </SourceFiles>
  </CoSimulation>
  <UnitDefinitions>
    <Unit name="1"/>
    <Unit name="m">
      <BaseUnit m="1"/>
    </Unit>
    <Unit name="m/s">
      <BaseUnit m="1" s="-1"/>
    </Unit>
    <Unit name="m/s2">
      <BaseUnit m="1" s="-2"/>
    </Unit>
  </UnitDefinitions>
  <LogCategories>
    <Category name="logEvents" description="Events and other information (only with logging on)"/>
    <Category name="logStatusError" description="Errors: invalid calls, invalid value references, failed checks"/>
  </LogCategories>
  <DefaultExperiment startTime="0" stopTime="3" tolerance="1e-06" stepSize="0.01"/>
  <ModelVariables>
    <!-- index 1 -->
    <ScalarVariable name="h" valueReference="0" description="height" causality="output" variability="continuous" initial="exact">
      <Real unit="m" start="1"/>
    </ScalarVariable>
    <!-- index 2 -->
    <ScalarVariable name="der(h)" valueReference="1" description="derivative of h" causality="local" variability="continuous" initial="calculated">
      <Real unit="m/s" derivative="1"/>
    </ScalarVariable>
    <!-- index 3 -->
    <ScalarVariable name="v" valueReference="2" description="velocity (positive up)" causality="output" variability="continuous" initial="exact">
      <Real unit="m/s" start="0"/>
    </ScalarVariable>
    <!-- index 4 -->
    <ScalarVariable name="der(v)" valueReference="3" description="derivative of v" causality="local" variability="continuous" initial="calculated">
      <Real unit="m/s2" derivative="3"/>
    </ScalarVariable>
    <!-- index 5 -->
    <ScalarVariable name="g" valueReference="4" description="gravity acceleration" causality="parameter" variability="fixed" initial="exact">
      <Real unit="m/s2" start="-9.81"/>
    </ScalarVariable>
    <!-- index 6 -->
    <ScalarVariable name="e" valueReference="5" description="coefficient of restitution" causality="parameter" variability="tunable" initial="exact">
      <Real unit="1" start="0.7"/>
    </ScalarVariable>
  </ModelVariables>
  <ModelStructure>
    <Outputs>
      <Unknown index="1"/>
      <Unknown index="3"/>
    </Outputs>
    <Derivatives>
      <Unknown index="2"/>
      <Unknown index="4"/>
    </Derivatives>
    <InitialUnknowns>
      <Unknown index="2"/>
      <Unknown index="4"/>
    </InitialUnknowns>
  </ModelStructure>
</fmiModelDescription>

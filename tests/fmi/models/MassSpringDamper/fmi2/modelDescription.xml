<?xml version="1.0" encoding="UTF-8"?>
<fmiModelDescription
  fmiVersion="2.0"
  modelName="MassSpringDamper"
  guid="{ctrlgraph-tests-fmi-MassSpringDamper-1}"
  description="Mass-spring-damper: m der(v) = F - c v - k x, der(x) = v"
  generationTool="ctrlgraph tests/fmi"
  variableNamingConvention="structured"
  numberOfEventIndicators="0">
  <ModelExchange modelIdentifier="MassSpringDamper" canGetAndSetFMUstate="true" canSerializeFMUstate="true" canNotUseMemoryManagementFunctions="true">
    <SourceFiles>
      <File name="MassSpringDamper.c"/>
    </SourceFiles>
  </ModelExchange>
  <CoSimulation modelIdentifier="MassSpringDamper" canHandleVariableCommunicationStepSize="true" canGetAndSetFMUstate="true" canSerializeFMUstate="true" canNotUseMemoryManagementFunctions="true">
    <SourceFiles>
      <File name="MassSpringDamper.c"/>
    </SourceFiles>
  </CoSimulation>
  <UnitDefinitions>
    <Unit name="N">
      <BaseUnit kg="1" m="1" s="-2"/>
    </Unit>
    <Unit name="N.s/m">
      <BaseUnit kg="1" s="-1"/>
    </Unit>
    <Unit name="N/m">
      <BaseUnit kg="1" s="-2"/>
    </Unit>
    <Unit name="kg">
      <BaseUnit kg="1"/>
    </Unit>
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
  <DefaultExperiment startTime="0" stopTime="10" tolerance="1e-06" stepSize="0.01"/>
  <ModelVariables>
    <!-- index 1 -->
    <ScalarVariable name="x" valueReference="0" description="position" causality="output" variability="continuous" initial="exact">
      <Real unit="m" start="0"/>
    </ScalarVariable>
    <!-- index 2 -->
    <ScalarVariable name="v" valueReference="1" description="velocity" causality="output" variability="continuous" initial="exact">
      <Real unit="m/s" start="0"/>
    </ScalarVariable>
    <!-- index 3 -->
    <ScalarVariable name="der(x)" valueReference="2" description="derivative of x" causality="local" variability="continuous" initial="calculated">
      <Real unit="m/s" derivative="1"/>
    </ScalarVariable>
    <!-- index 4 -->
    <ScalarVariable name="der(v)" valueReference="3" description="derivative of v" causality="local" variability="continuous" initial="calculated">
      <Real unit="m/s2" derivative="2"/>
    </ScalarVariable>
    <!-- index 5 -->
    <ScalarVariable name="m" valueReference="4" description="mass (must be positive)" causality="parameter" variability="fixed" initial="exact">
      <Real unit="kg" start="1"/>
    </ScalarVariable>
    <!-- index 6 -->
    <ScalarVariable name="k" valueReference="5" description="spring constant" causality="parameter" variability="fixed" initial="exact">
      <Real unit="N/m" start="4"/>
    </ScalarVariable>
    <!-- index 7 -->
    <ScalarVariable name="c" valueReference="6" description="damping coefficient" causality="parameter" variability="tunable" initial="exact">
      <Real unit="N.s/m" start="0.4"/>
    </ScalarVariable>
    <!-- index 8 -->
    <ScalarVariable name="F" valueReference="7" description="applied force" causality="input" variability="continuous">
      <Real unit="N" start="0"/>
    </ScalarVariable>
  </ModelVariables>
  <ModelStructure>
    <Outputs>
      <Unknown index="1"/>
      <Unknown index="2"/>
    </Outputs>
    <Derivatives>
      <Unknown index="3"/>
      <Unknown index="4"/>
    </Derivatives>
    <InitialUnknowns>
      <Unknown index="3"/>
      <Unknown index="4"/>
    </InitialUnknowns>
  </ModelStructure>
</fmiModelDescription>

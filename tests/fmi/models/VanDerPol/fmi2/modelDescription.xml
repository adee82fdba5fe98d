<?xml version="1.0" encoding="UTF-8"?>
<fmiModelDescription
  fmiVersion="2.0"
  modelName="VanDerPol"
  guid="{ctrlgraph-tests-fmi-VanDerPol-1}"
  description="Van der Pol oscillator: der(x0) = x1, der(x1) = mu (1 - x0^2) x1 - x0 + u"
  generationTool="ctrlgraph tests/fmi"
  variableNamingConvention="structured"
  numberOfEventIndicators="0">
  <ModelExchange modelIdentifier="VanDerPol" canGetAndSetFMUstate="true" canSerializeFMUstate="true" canNotUseMemoryManagementFunctions="true">
    <SourceFiles>
      <File name="VanDerPol.c"/>
    </SourceFiles>
  </ModelExchange>
  <CoSimulation modelIdentifier="VanDerPol" canHandleVariableCommunicationStepSize="true" canGetAndSetFMUstate="true" canSerializeFMUstate="true" canNotUseMemoryManagementFunctions="true">
    <SourceFiles>
      <File name="VanDerPol.c"/>
    </SourceFiles>
  </CoSimulation>
  <LogCategories>
    <Category name="logEvents" description="Events and other information (only with logging on)"/>
    <Category name="logStatusError" description="Errors: invalid calls, invalid value references, failed checks"/>
  </LogCategories>
  <DefaultExperiment startTime="0" stopTime="10" tolerance="1e-06" stepSize="0.01"/>
  <ModelVariables>
    <!-- index 1 -->
    <ScalarVariable name="x0" valueReference="0" description="first state" causality="output" variability="continuous" initial="exact">
      <Real start="2"/>
    </ScalarVariable>
    <!-- index 2 -->
    <ScalarVariable name="x1" valueReference="1" description="second state" causality="output" variability="continuous" initial="exact">
      <Real start="0"/>
    </ScalarVariable>
    <!-- index 3 -->
    <ScalarVariable name="der(x0)" valueReference="2" description="derivative of x0" causality="local" variability="continuous" initial="calculated">
      <Real derivative="1"/>
    </ScalarVariable>
    <!-- index 4 -->
    <ScalarVariable name="der(x1)" valueReference="3" description="derivative of x1" causality="local" variability="continuous" initial="calculated">
      <Real derivative="2"/>
    </ScalarVariable>
    <!-- index 5 -->
    <ScalarVariable name="mu" valueReference="4" description="damping parameter" causality="parameter" variability="fixed" initial="exact">
      <Real start="1"/>
    </ScalarVariable>
    <!-- index 6 -->
    <ScalarVariable name="u" valueReference="5" description="input added to der(x1)" causality="input" variability="continuous">
      <Real start="0"/>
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

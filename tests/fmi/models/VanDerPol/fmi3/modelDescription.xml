<?xml version="1.0" encoding="UTF-8"?>
<fmiModelDescription
  fmiVersion="3.0"
  modelName="VanDerPol"
  instantiationToken="{ctrlgraph-tests-fmi-VanDerPol-1}"
  description="Van der Pol oscillator: der(x0) = x1, der(x1) = mu (1 - x0^2) x1 - x0 + u"
  generationTool="ctrlgraph tests/fmi"
  variableNamingConvention="structured">
  <ModelExchange modelIdentifier="VanDerPol" needsCompletedIntegratorStep="true" canGetAndSetFMUState="true" canSerializeFMUState="true"/>
  <CoSimulation modelIdentifier="VanDerPol" canHandleVariableCommunicationStepSize="true" canGetAndSetFMUState="true" canSerializeFMUState="true"/>
  <UnitDefinitions>
    <Unit name="s">
      <BaseUnit s="1"/>
    </Unit>
  </UnitDefinitions>
  <LogCategories>
    <Category name="logEvents" description="Events and other information (only with logging on)"/>
    <Category name="logStatusError" description="Errors: invalid calls, invalid value references, failed checks"/>
  </LogCategories>
  <DefaultExperiment startTime="0" stopTime="10" tolerance="1e-06" stepSize="0.01"/>
  <ModelVariables>
    <Float64 name="time" valueReference="1000" description="simulation time" causality="independent" variability="continuous" unit="s"/>
    <Float64 name="x0" valueReference="0" description="first state" causality="output" variability="continuous" initial="exact" start="2"/>
    <Float64 name="x1" valueReference="1" description="second state" causality="output" variability="continuous" initial="exact" start="0"/>
    <Float64 name="der(x0)" valueReference="2" description="derivative of x0" causality="local" variability="continuous" derivative="0"/>
    <Float64 name="der(x1)" valueReference="3" description="derivative of x1" causality="local" variability="continuous" derivative="1"/>
    <Float64 name="mu" valueReference="4" description="damping parameter" causality="parameter" variability="fixed" initial="exact" start="1"/>
    <Float64 name="u" valueReference="5" description="input added to der(x1)" causality="input" variability="continuous" start="0"/>
  </ModelVariables>
  <ModelStructure>
    <Output valueReference="0"/>
    <Output valueReference="1"/>
    <ContinuousStateDerivative valueReference="2"/>
    <ContinuousStateDerivative valueReference="3"/>
    <InitialUnknown valueReference="2"/>
    <InitialUnknown valueReference="3"/>
  </ModelStructure>
</fmiModelDescription>

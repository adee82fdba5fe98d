<?xml version="1.0" encoding="UTF-8"?>
<fmiModelDescription
  fmiVersion="3.0"
  modelName="MassSpringDamper"
  instantiationToken="{ctrlgraph-tests-fmi-MassSpringDamper-1}"
  description="Mass-spring-damper: m der(v) = F - c v - k x, der(x) = v"
  generationTool="ctrlgraph tests/fmi"
  variableNamingConvention="structured">
  <ModelExchange modelIdentifier="MassSpringDamper" needsCompletedIntegratorStep="true" canGetAndSetFMUState="true" canSerializeFMUState="true"/>
  <CoSimulation modelIdentifier="MassSpringDamper" canHandleVariableCommunicationStepSize="true" canGetAndSetFMUState="true" canSerializeFMUState="true"/>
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
    <Float64 name="x" valueReference="0" description="position" causality="output" variability="continuous" initial="exact" unit="m" start="0"/>
    <Float64 name="v" valueReference="1" description="velocity" causality="output" variability="continuous" initial="exact" unit="m/s" start="0"/>
    <Float64 name="der(x)" valueReference="2" description="derivative of x" causality="local" variability="continuous" unit="m/s" derivative="0"/>
    <Float64 name="der(v)" valueReference="3" description="derivative of v" causality="local" variability="continuous" unit="m/s2" derivative="1"/>
    <Float64 name="m" valueReference="4" description="mass (must be positive)" causality="parameter" variability="fixed" initial="exact" unit="kg" start="1"/>
    <Float64 name="k" valueReference="5" description="spring constant" causality="parameter" variability="fixed" initial="exact" unit="N/m" start="4"/>
    <Float64 name="c" valueReference="6" description="damping coefficient" causality="parameter" variability="tunable" initial="exact" unit="N.s/m" start="0.4"/>
    <Float64 name="F" valueReference="7" description="applied force" causality="input" variability="continuous" unit="N" start="0"/>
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

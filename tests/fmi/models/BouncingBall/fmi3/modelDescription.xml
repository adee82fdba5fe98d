<?xml version="1.0" encoding="UTF-8"?>
<fmiModelDescription
  fmiVersion="3.0"
  modelName="BouncingBall"
  instantiationToken="{ctrlgraph-tests-fmi-BouncingBall-1}"
  description="Bouncing ball: der(h) = v, der(v) = g; at h = 0 going down v := -e v; rests once the rebound speed is below 0.1 m/s"
  generationTool="ctrlgraph tests/fmi"
  variableNamingConvention="structured">
  <ModelExchange modelIdentifier="BouncingBall" needsCompletedIntegratorStep="true" canGetAndSetFMUState="true" canSerializeFMUState="true"/>
  <CoSimulation modelIdentifier="BouncingBall" canHandleVariableCommunicationStepSize="true" canGetAndSetFMUState="true" canSerializeFMUState="true"/>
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
    <Unit name="s">
      <BaseUnit s="1"/>
    </Unit>
  </UnitDefinitions>
  <LogCategories>
    <Category name="logEvents" description="Events and other information (only with logging on)"/>
    <Category name="logStatusError" description="Errors: invalid calls, invalid value references, failed checks"/>
  </LogCategories>
  <DefaultExperiment startTime="0" stopTime="3" tolerance="1e-06" stepSize="0.01"/>
  <ModelVariables>
    <Float64 name="time" valueReference="1000" description="simulation time" causality="independent" variability="continuous" unit="s"/>
    <Float64 name="h" valueReference="0" description="height" causality="output" variability="continuous" initial="exact" unit="m" start="1"/>
    <Float64 name="der(h)" valueReference="1" description="derivative of h" causality="local" variability="continuous" unit="m/s" derivative="0"/>
    <Float64 name="v" valueReference="2" description="velocity (positive up)" causality="output" variability="continuous" initial="exact" unit="m/s" start="0"/>
    <Float64 name="der(v)" valueReference="3" description="derivative of v" causality="local" variability="continuous" unit="m/s2" derivative="2"/>
    <Float64 name="g" valueReference="4" description="gravity acceleration" causality="parameter" variability="fixed" initial="exact" unit="m/s2" start="-9.81"/>
    <Float64 name="e" valueReference="5" description="coefficient of restitution" causality="parameter" variability="tunable" initial="exact" unit="1" start="0.7"/>
  </ModelVariables>
  <ModelStructure>
    <Output valueReference="0"/>
    <Output valueReference="2"/>
    <ContinuousStateDerivative valueReference="1"/>
    <ContinuousStateDerivative valueReference="3"/>
    <InitialUnknown valueReference="1"/>
    <InitialUnknown valueReference="3"/>
    <EventIndicator valueReference="0"/>
  </ModelStructure>
</fmiModelDescription>

<?xml version="1.0" encoding="UTF-8"?>
<fmiModelDescription fmiVersion="2.0" modelName="anytype" guid="{5b0c27a4-8a0e-4a6f-9a7e-2f1c0d6b9e21}"
  description="Test FMU: every FMI 2.0 type, events, terminate" variableNamingConvention="flat" numberOfEventIndicators="0">
  <CoSimulation modelIdentifier="anytype" canHandleVariableCommunicationStepSize="true"/>
  <TypeDefinitions>
    <SimpleType name="Mode">
      <Enumeration>
        <Item name="low" value="1"/>
        <Item name="mid" value="2"/>
        <Item name="high" value="3"/>
      </Enumeration>
    </SimpleType>
  </TypeDefinitions>
  <DefaultExperiment startTime="0" stopTime="2" stepSize="0.25"/>
  <ModelVariables>
    <ScalarVariable name="time" valueReference="0" causality="independent" variability="continuous"><Real/></ScalarVariable>
    <ScalarVariable name="f64_in" valueReference="1" causality="input" variability="continuous"><Real start="1.25"/></ScalarVariable>
    <ScalarVariable name="f64_out" valueReference="2" causality="output" variability="continuous"><Real/></ScalarVariable>
    <ScalarVariable name="i32_in" valueReference="3" causality="input" variability="discrete"><Integer start="-2000000000"/></ScalarVariable>
    <ScalarVariable name="i32_out" valueReference="4" causality="output" variability="discrete"><Integer/></ScalarVariable>
    <ScalarVariable name="b_in" valueReference="5" causality="input" variability="discrete"><Boolean start="false"/></ScalarVariable>
    <ScalarVariable name="b_out" valueReference="6" causality="output" variability="discrete"><Boolean/></ScalarVariable>
    <ScalarVariable name="s_in" valueReference="7" causality="input" variability="discrete"><String start="abc"/></ScalarVariable>
    <ScalarVariable name="s_out" valueReference="8" causality="output" variability="discrete"><String/></ScalarVariable>
    <ScalarVariable name="e_in" valueReference="9" causality="input" variability="discrete"><Enumeration declaredType="Mode" start="2"/></ScalarVariable>
    <ScalarVariable name="e_out" valueReference="10" causality="output" variability="discrete"><Enumeration declaredType="Mode"/></ScalarVariable>
    <ScalarVariable name="k" valueReference="11" causality="parameter" variability="fixed"><Integer start="1"/></ScalarVariable>
    <ScalarVariable name="kt" valueReference="12" causality="parameter" variability="tunable"><Real start="0.5"/></ScalarVariable>
    <ScalarVariable name="kt_out" valueReference="13" causality="output" variability="continuous"><Real/></ScalarVariable>
    <ScalarVariable name="ticks" valueReference="14" causality="output" variability="discrete"><Integer/></ScalarVariable>
    <ScalarVariable name="t_event" valueReference="15" causality="parameter" variability="fixed"><Real start="0.5"/></ScalarVariable>
    <ScalarVariable name="t_stop" valueReference="16" causality="parameter" variability="fixed"><Real start="1e300"/></ScalarVariable>
  </ModelVariables>
  <ModelStructure>
    <Outputs>
      <Unknown index="3" dependencies="2"/>
      <Unknown index="5" dependencies="4"/>
      <Unknown index="7" dependencies="6"/>
      <Unknown index="9" dependencies="8"/>
      <Unknown index="11" dependencies="10"/>
      <Unknown index="14" dependencies=""/>
      <Unknown index="15" dependencies=""/>
    </Outputs>
  </ModelStructure>
</fmiModelDescription>

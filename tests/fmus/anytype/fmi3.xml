<?xml version="1.0" encoding="UTF-8"?>
<fmiModelDescription fmiVersion="3.0" modelName="anytype" instantiationToken="{8c4e810f-3df3-4a00-8276-176fa3c05b6e}"
  description="Test FMU: every FMI 3.0 type, arrays, events, terminate">
  <CoSimulation modelIdentifier="anytype" canHandleVariableCommunicationStepSize="true" hasEventMode="true"/>
  <UnitDefinitions>
    <Unit name="m"><BaseUnit m="1"/></Unit>
  </UnitDefinitions>
  <TypeDefinitions>
    <EnumerationType name="Mode">
      <Item name="low" value="1"/>
      <Item name="mid" value="2"/>
      <Item name="high" value="3"/>
    </EnumerationType>
  </TypeDefinitions>
  <LogCategories>
    <Category name="logStatusError"/>
  </LogCategories>
  <DefaultExperiment startTime="0" stopTime="2" stepSize="0.25"/>
  <ModelVariables>
    <Float64 name="time" valueReference="0" causality="independent" variability="continuous"/>
    <Float32 name="f32_in" valueReference="1" causality="input" start="0.5"/>
    <Float32 name="f32_out" valueReference="2" causality="output"/>
    <Float64 name="f64_in" valueReference="3" causality="input" start="1.25" unit="m"/>
    <Float64 name="f64_out" valueReference="4" causality="output" unit="m"/>
    <Int8 name="i8_in" valueReference="5" causality="input" variability="discrete" start="-3"/>
    <Int8 name="i8_out" valueReference="6" causality="output" variability="discrete"/>
    <UInt8 name="u8_in" valueReference="7" causality="input" variability="discrete" start="250"/>
    <UInt8 name="u8_out" valueReference="8" causality="output" variability="discrete"/>
    <Int16 name="i16_in" valueReference="9" causality="input" variability="discrete" start="-30000"/>
    <Int16 name="i16_out" valueReference="10" causality="output" variability="discrete"/>
    <UInt16 name="u16_in" valueReference="11" causality="input" variability="discrete" start="65000"/>
    <UInt16 name="u16_out" valueReference="12" causality="output" variability="discrete"/>
    <Int32 name="i32_in" valueReference="13" causality="input" variability="discrete" start="-2000000000" min="-2000000000" max="2000000000"/>
    <Int32 name="i32_out" valueReference="14" causality="output" variability="discrete"/>
    <UInt32 name="u32_in" valueReference="15" causality="input" variability="discrete" start="4000000000"/>
    <UInt32 name="u32_out" valueReference="16" causality="output" variability="discrete"/>
    <Int64 name="i64_in" valueReference="17" causality="input" variability="discrete" start="-9000000000000000000"/>
    <Int64 name="i64_out" valueReference="18" causality="output" variability="discrete"/>
    <UInt64 name="u64_in" valueReference="19" causality="input" variability="discrete" start="18000000000000000000"/>
    <UInt64 name="u64_out" valueReference="20" causality="output" variability="discrete"/>
    <Boolean name="b_in" valueReference="21" causality="input" variability="discrete" start="false"/>
    <Boolean name="b_out" valueReference="22" causality="output" variability="discrete"/>
    <String name="s_in" valueReference="23" causality="input" variability="discrete"><Start value="abc"/></String>
    <String name="s_out" valueReference="24" causality="output" variability="discrete"/>
    <Binary name="bin_in" valueReference="25" causality="input" variability="discrete"><Start value="0102ff"/></Binary>
    <Binary name="bin_out" valueReference="26" causality="output" variability="discrete"/>
    <Enumeration name="e_in" valueReference="27" declaredType="Mode" causality="input" variability="discrete" start="2"/>
    <Enumeration name="e_out" valueReference="28" declaredType="Mode" causality="output" variability="discrete"/>
    <UInt64 name="n" valueReference="29" causality="structuralParameter" variability="fixed" start="3" min="1" max="4"/>
    <Float64 name="u" valueReference="30" causality="input" start="1 2 3"><Dimension valueReference="29"/></Float64>
    <Float64 name="y" valueReference="31" causality="output"><Dimension valueReference="29"/></Float64>
    <Int32 name="ia" valueReference="32" causality="output" variability="discrete"><Dimension start="2"/></Int32>
    <Int32 name="k" valueReference="33" causality="parameter" variability="fixed" start="1"/>
    <Float64 name="kt" valueReference="34" causality="parameter" variability="tunable" start="0.5"/>
    <Float64 name="kt_out" valueReference="35" causality="output"/>
    <Int32 name="ticks" valueReference="36" causality="output" variability="discrete"/>
    <Float64 name="t_event" valueReference="37" causality="parameter" variability="fixed" start="0.5"/>
    <Float64 name="t_stop" valueReference="38" causality="parameter" variability="fixed" start="1e300"/>
  </ModelVariables>
  <ModelStructure>
    <Output valueReference="2" dependencies="1"/>
    <Output valueReference="4" dependencies="3"/>
    <Output valueReference="6" dependencies="5"/>
    <Output valueReference="8" dependencies="7"/>
    <Output valueReference="10" dependencies="9"/>
    <Output valueReference="12" dependencies="11"/>
    <Output valueReference="14" dependencies="13"/>
    <Output valueReference="16" dependencies="15"/>
    <Output valueReference="18" dependencies="17"/>
    <Output valueReference="20" dependencies="19"/>
    <Output valueReference="22" dependencies="21"/>
    <Output valueReference="24" dependencies="23"/>
    <Output valueReference="26" dependencies="25"/>
    <Output valueReference="28" dependencies="27"/>
    <Output valueReference="31" dependencies="30"/>
    <Output valueReference="32" dependencies="13"/>
    <Output valueReference="35" dependencies=""/>
    <Output valueReference="36" dependencies=""/>
  </ModelStructure>
</fmiModelDescription>

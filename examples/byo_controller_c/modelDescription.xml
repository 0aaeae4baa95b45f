<?xml version="1.0" encoding="UTF-8"?>
<!-- Written by hand, as a C tool would export it: the variables in the order
     of their value references (LqrController.c's enum), so index = vr + 1. -->
<fmiModelDescription fmiVersion="2.0" modelName="LqrController" guid="{b6f0a3de-2c61-4f0e-9d7a-5e1c3b8f2a47}"
    description="Discrete LQR about hover of a quadcopter with a cable-suspended payload (plain C)"
    generationTool="hand-written C" variableNamingConvention="flat" numberOfEventIndicators="0">
  <CoSimulation modelIdentifier="LqrController" needsExecutionTool="false"
      canHandleVariableCommunicationStepSize="true" canInterpolateInputs="false"
      canBeInstantiatedOnlyOncePerProcess="false" canNotUseMemoryManagementFunctions="true"
      canGetAndSetFMUstate="false" canSerializeFMUstate="false"/>
  <UnitDefinitions>
    <Unit name="m"><BaseUnit m="1"/></Unit>
    <Unit name="m/s"><BaseUnit m="1" s="-1"/></Unit>
    <Unit name="m/s2"><BaseUnit m="1" s="-2"/></Unit>
    <Unit name="rad"><BaseUnit rad="1"/></Unit>
    <Unit name="rad/s"><BaseUnit rad="1" s="-1"/></Unit>
    <Unit name="N"><BaseUnit kg="1" m="1" s="-2"/></Unit>
    <Unit name="N.m"><BaseUnit kg="1" m="2" s="-2"/></Unit>
    <Unit name="kg"><BaseUnit kg="1"/></Unit>
  </UnitDefinitions>
  <DefaultExperiment startTime="0.0" stepSize="0.01"/>
  <ModelVariables>
    <!-- index 1 -->
    <ScalarVariable name="x_Q" valueReference="0" description="quad position along x" causality="input" variability="continuous">
      <Real unit="m" start="0.0"/>
    </ScalarVariable>
    <!-- index 2 -->
    <ScalarVariable name="z_Q" valueReference="1" description="quad altitude (z up)" causality="input" variability="continuous">
      <Real unit="m" start="0.0"/>
    </ScalarVariable>
    <!-- index 3 -->
    <ScalarVariable name="vx_Q" valueReference="2" description="quad velocity along x" causality="input" variability="continuous">
      <Real unit="m/s" start="0.0"/>
    </ScalarVariable>
    <!-- index 4 -->
    <ScalarVariable name="vz_Q" valueReference="3" description="quad vertical velocity" causality="input" variability="continuous">
      <Real unit="m/s" start="0.0"/>
    </ScalarVariable>
    <!-- index 5 -->
    <ScalarVariable name="theta" valueReference="4" description="quad pitch" causality="input" variability="continuous">
      <Real unit="rad" start="0.0"/>
    </ScalarVariable>
    <!-- index 6 -->
    <ScalarVariable name="omega_y" valueReference="5" description="quad pitch rate" causality="input" variability="continuous">
      <Real unit="rad/s" start="0.0"/>
    </ScalarVariable>
    <!-- index 7 -->
    <ScalarVariable name="phi_l" valueReference="6" description="swing angle (estimated)" causality="input" variability="continuous">
      <Real unit="rad" start="0.0"/>
    </ScalarVariable>
    <!-- index 8 -->
    <ScalarVariable name="phi_l_dot" valueReference="7" description="swing rate (estimated)" causality="input" variability="continuous">
      <Real unit="rad/s" start="0.0"/>
    </ScalarVariable>
    <!-- index 9 -->
    <ScalarVariable name="x_d" valueReference="8" description="commanded position along x" causality="input" variability="continuous">
      <Real unit="m" start="0.0"/>
    </ScalarVariable>
    <!-- index 10 -->
    <ScalarVariable name="z_d" valueReference="9" description="commanded altitude" causality="input" variability="continuous">
      <Real unit="m" start="0.0"/>
    </ScalarVariable>
    <!-- index 11 -->
    <ScalarVariable name="vx_d" valueReference="10" description="commanded velocity along x" causality="input" variability="continuous">
      <Real unit="m/s" start="0.0"/>
    </ScalarVariable>
    <!-- index 12 -->
    <ScalarVariable name="vz_d" valueReference="11" description="commanded vertical velocity" causality="input" variability="continuous">
      <Real unit="m/s" start="0.0"/>
    </ScalarVariable>
    <!-- index 13 -->
    <ScalarVariable name="ax_d" valueReference="12" description="commanded acceleration along x" causality="input" variability="continuous">
      <Real unit="m/s2" start="0.0"/>
    </ScalarVariable>
    <!-- index 14 -->
    <ScalarVariable name="az_d" valueReference="13" description="commanded vertical acceleration" causality="input" variability="continuous">
      <Real unit="m/s2" start="0.0"/>
    </ScalarVariable>
    <!-- index 15 -->
    <ScalarVariable name="u1" valueReference="14" description="total thrust command" causality="output" variability="continuous" initial="calculated">
      <Real unit="N"/>
    </ScalarVariable>
    <!-- index 16 -->
    <ScalarVariable name="tau_y" valueReference="15" description="pitch torque command" causality="output" variability="continuous" initial="calculated">
      <Real unit="N.m"/>
    </ScalarVariable>
    <!-- index 17 -->
    <ScalarVariable name="m_Q" valueReference="16" description="quadcopter mass (feedforward)" causality="parameter" variability="fixed" initial="exact">
      <Real unit="kg" start="1.0"/>
    </ScalarVariable>
    <!-- index 18 -->
    <ScalarVariable name="m_l" valueReference="17" description="payload mass (feedforward)" causality="parameter" variability="fixed" initial="exact">
      <Real unit="kg" start="0.5"/>
    </ScalarVariable>
    <!-- index 19 -->
    <ScalarVariable name="g" valueReference="18" description="gravitational acceleration (feedforward)" causality="parameter" variability="fixed" initial="exact">
      <Real unit="m/s2" start="9.81"/>
    </ScalarVariable>
  </ModelVariables>
  <ModelStructure>
    <Outputs>
      <Unknown index="15" dependencies=""/>
      <Unknown index="16" dependencies=""/>
    </Outputs>
    <InitialUnknowns>
      <Unknown index="15" dependencies="1 2 3 4 5 6 7 8 9 10 11 12 13 14 17 18 19"/>
      <Unknown index="16" dependencies="1 2 3 4 5 6 7 8 9 10 11 12 13 14 17 18 19"/>
    </InitialUnknowns>
  </ModelStructure>
</fmiModelDescription>

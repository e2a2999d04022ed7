<?xml version="1.0" encoding="UTF-8"?>
<fmiModelDescription
  fmiVersion="2.0"
  modelName="HeliPlant"
  guid="{6b2f3c1e-7d4a-4f0e-9a51-2d8c5e0b7a13}"
  description="2-DOF helicopter (pitch, yaw) of eqs (1)-(2) with acceleration-level disturbance, 24 V amplifier clipping and fixed-step RK4"
  author="heli-cosim"
  version="1.0"
  generationTool="heli-cosim"
  variableNamingConvention="structured"
  numberOfEventIndicators="0">

  <CoSimulation
    modelIdentifier="HeliPlant"
    needsExecutionTool="false"
    canHandleVariableCommunicationStepSize="true"
    canInterpolateInputs="false"
    maxOutputDerivativeOrder="0"
    canRunAsynchronuously="false"
    canBeInstantiatedOnlyOncePerProcess="false"
    canNotUseMemoryManagementFunctions="true"
    canGetAndSetFMUstate="true"
    canSerializeFMUstate="true"
    providesDirectionalDerivative="false">
    <SourceFiles>
      <File name="heli_plant.c"/>
      <File name="fmi2_glue.c"/>
    </SourceFiles>
  </CoSimulation>

  <UnitDefinitions>
    <Unit name="V"><BaseUnit kg="1" m="2" s="-3" A="-1"/></Unit>
    <Unit name="rad"><BaseUnit rad="1"/></Unit>
    <Unit name="rad/s"><BaseUnit rad="1" s="-1"/></Unit>
    <Unit name="rad/s2"><BaseUnit rad="1" s="-2"/></Unit>
    <Unit name="kg.m2"><BaseUnit kg="1" m="2"/></Unit>
    <Unit name="kg"><BaseUnit kg="1"/></Unit>
    <Unit name="m"><BaseUnit m="1"/></Unit>
    <Unit name="s"><BaseUnit s="1"/></Unit>
    <Unit name="m/s2"><BaseUnit m="1" s="-2"/></Unit>
    <Unit name="N.m.s/rad"><BaseUnit kg="1" m="2" s="-1" rad="-1"/></Unit>
    <Unit name="N.m/V"><BaseUnit s="1" A="1"/></Unit>
  </UnitDefinitions>

  <LogCategories>
    <Category name="logStatusWarning" description="Messages with status fmi2Warning"/>
    <Category name="logStatusDiscard" description="Messages with status fmi2Discard"/>
    <Category name="logStatusError" description="Messages with status fmi2Error"/>
    <Category name="logStatusFatal" description="Messages with status fmi2Fatal"/>
    <Category name="logAll" description="All messages"/>
  </LogCategories>

  <DefaultExperiment startTime="0" stopTime="40" stepSize="0.001"/>

  <ModelVariables>
    <!-- index 1 --><ScalarVariable name="Vp" valueReference="0" causality="input" variability="continuous" description="Pitch motor voltage command (clipped to +-V_max by the amplifier)"><Real start="0" unit="V"/></ScalarVariable>
    <!-- index 2 --><ScalarVariable name="Vy" valueReference="1" causality="input" variability="continuous" description="Yaw motor voltage command (clipped to +-V_max by the amplifier)"><Real start="0" unit="V"/></ScalarVariable>
    <!-- index 3 --><ScalarVariable name="d_pitch" valueReference="2" causality="input" variability="continuous" description="External disturbance on the pitch acceleration, d_1(t) of (4)"><Real start="0" unit="rad/s2"/></ScalarVariable>
    <!-- index 4 --><ScalarVariable name="d_yaw" valueReference="3" causality="input" variability="continuous" description="External disturbance on the yaw acceleration, d_2(t) of (4)"><Real start="0" unit="rad/s2"/></ScalarVariable>
    <!-- index 5 --><ScalarVariable name="theta" valueReference="4" causality="output" variability="continuous" initial="calculated" description="Measured pitch angle (the true angle with the default exact sensors)"><Real unit="rad"/></ScalarVariable>
    <!-- index 6 --><ScalarVariable name="phi" valueReference="5" causality="output" variability="continuous" initial="calculated" description="Measured yaw angle (the true angle with the default exact sensors)"><Real unit="rad"/></ScalarVariable>
    <!-- index 7 --><ScalarVariable name="theta_dot" valueReference="6" causality="output" variability="continuous" initial="calculated" description="Measured pitch rate (see rate_filter_cutoff)"><Real unit="rad/s"/></ScalarVariable>
    <!-- index 8 --><ScalarVariable name="phi_dot" valueReference="7" causality="output" variability="continuous" initial="calculated" description="Measured yaw rate (see rate_filter_cutoff)"><Real unit="rad/s"/></ScalarVariable>
    <!-- index 9 --><ScalarVariable name="Jp" valueReference="8" causality="parameter" variability="fixed" initial="exact" description="Moment of inertia about the pitch axis"><Real start="0.0215" unit="kg.m2" min="1e-12"/></ScalarVariable>
    <!-- index 10 --><ScalarVariable name="Jy" valueReference="9" causality="parameter" variability="fixed" initial="exact" description="Moment of inertia about the yaw axis"><Real start="0.0237" unit="kg.m2" min="1e-12"/></ScalarVariable>
    <!-- index 11 --><ScalarVariable name="Ma" valueReference="10" causality="parameter" variability="fixed" initial="exact" description="Total moving mass of the body"><Real start="1.075" unit="kg" min="0"/></ScalarVariable>
    <!-- index 12 --><ScalarVariable name="Dp" valueReference="11" causality="parameter" variability="fixed" initial="exact" description="Viscous friction about the pitch axis (Table 1 prints N/V)"><Real start="0.0071" unit="N.m.s/rad" min="0"/></ScalarVariable>
    <!-- index 13 --><ScalarVariable name="Dy" valueReference="12" causality="parameter" variability="fixed" initial="exact" description="Viscous friction about the yaw axis (Table 1 prints N/V)"><Real start="0.022" unit="N.m.s/rad" min="0"/></ScalarVariable>
    <!-- index 14 --><ScalarVariable name="la" valueReference="13" causality="parameter" variability="fixed" initial="exact" description="Distance from the pivot to the centre of mass"><Real start="0.002" unit="m" min="0"/></ScalarVariable>
    <!-- index 15 --><ScalarVariable name="Kpp" valueReference="14" causality="parameter" variability="fixed" initial="exact" description="Thrust torque constant, pitch torque per pitch voltage"><Real start="0.0011" unit="N.m/V"/></ScalarVariable>
    <!-- index 16 --><ScalarVariable name="Kpy" valueReference="15" causality="parameter" variability="fixed" initial="exact" description="Thrust torque constant, pitch torque per yaw voltage"><Real start="0.0021" unit="N.m/V"/></ScalarVariable>
    <!-- index 17 --><ScalarVariable name="Kyp" valueReference="16" causality="parameter" variability="fixed" initial="exact" description="Thrust torque constant, yaw torque per pitch voltage"><Real start="-0.0027" unit="N.m/V"/></ScalarVariable>
    <!-- index 18 --><ScalarVariable name="Kyy" valueReference="17" causality="parameter" variability="fixed" initial="exact" description="Thrust torque constant, yaw torque per yaw voltage"><Real start="0.0022" unit="N.m/V"/></ScalarVariable>
    <!-- index 19 --><ScalarVariable name="g" valueReference="18" causality="parameter" variability="fixed" initial="exact" description="Gravitational acceleration"><Real start="9.81" unit="m/s2" min="1e-12"/></ScalarVariable>
    <!-- index 20 --><ScalarVariable name="V_max" valueReference="19" causality="parameter" variability="fixed" initial="exact" description="Amplifier voltage limit: inputs are clipped to +-V_max"><Real start="24" unit="V" min="1e-12"/></ScalarVariable>
    <!-- index 21 --><ScalarVariable name="theta_0" valueReference="20" causality="parameter" variability="fixed" initial="exact" description="Initial pitch angle"><Real start="0" unit="rad"/></ScalarVariable>
    <!-- index 22 --><ScalarVariable name="phi_0" valueReference="21" causality="parameter" variability="fixed" initial="exact" description="Initial yaw angle"><Real start="0" unit="rad"/></ScalarVariable>
    <!-- index 23 --><ScalarVariable name="theta_dot_0" valueReference="22" causality="parameter" variability="fixed" initial="exact" description="Initial pitch rate"><Real start="0" unit="rad/s"/></ScalarVariable>
    <!-- index 24 --><ScalarVariable name="phi_dot_0" valueReference="23" causality="parameter" variability="fixed" initial="exact" description="Initial yaw rate"><Real start="0" unit="rad/s"/></ScalarVariable>
    <!-- index 25 --><ScalarVariable name="max_internal_step" valueReference="24" causality="parameter" variability="fixed" initial="exact" description="Largest internal RK4 step; each communication step is split into equal substeps no larger than this"><Real start="0.00025" unit="s" min="1e-12"/></ScalarVariable>
    <!-- index 26 --><ScalarVariable name="encoder_counts_pitch" valueReference="25" causality="parameter" variability="fixed" initial="exact" description="Pitch encoder counts per revolution; the measured theta is floored to a count (0: exact)"><Integer start="0" min="0"/></ScalarVariable>
    <!-- index 27 --><ScalarVariable name="encoder_counts_yaw" valueReference="26" causality="parameter" variability="fixed" initial="exact" description="Yaw encoder counts per revolution; the measured phi is floored to a count (0: exact)"><Integer start="0" min="0"/></ScalarVariable>
    <!-- index 28 --><ScalarVariable name="noise_std" valueReference="27" causality="parameter" variability="fixed" initial="exact" description="Standard deviation of the Gaussian noise added to both measured angles at every communication point"><Real start="0" unit="rad" min="0"/></ScalarVariable>
    <!-- index 29 --><ScalarVariable name="noise_seed" valueReference="28" causality="parameter" variability="fixed" initial="exact" description="Seed of the measurement noise (xorshift64*, Box-Muller); the sequence restarts at each initialisation"><Integer start="1" min="0"/></ScalarVariable>
    <!-- index 30 --><ScalarVariable name="rate_filter_cutoff" valueReference="29" causality="parameter" variability="fixed" initial="exact" description="0: the rate outputs are the true rates; else the filtered derivative wc s/(s + wc) of the measured angles (backward Euler at the communication step)"><Real start="0" unit="rad/s" min="0"/></ScalarVariable>
    <!-- index 31 --><ScalarVariable name="theta_true" valueReference="30" causality="output" variability="continuous" initial="calculated" description="True pitch angle (theta is the measured one)"><Real unit="rad"/></ScalarVariable>
    <!-- index 32 --><ScalarVariable name="phi_true" valueReference="31" causality="output" variability="continuous" initial="calculated" description="True yaw angle (phi is the measured one)"><Real unit="rad"/></ScalarVariable>
    <!-- index 33 --><ScalarVariable name="theta_dot_true" valueReference="32" causality="output" variability="continuous" initial="calculated" description="True pitch rate"><Real unit="rad/s"/></ScalarVariable>
    <!-- index 34 --><ScalarVariable name="phi_dot_true" valueReference="33" causality="output" variability="continuous" initial="calculated" description="True yaw rate"><Real unit="rad/s"/></ScalarVariable>
  </ModelVariables>

  <ModelStructure>
    <Outputs>
      <Unknown index="5" dependencies=""/>
      <Unknown index="6" dependencies=""/>
      <Unknown index="7" dependencies=""/>
      <Unknown index="8" dependencies=""/>
      <Unknown index="31" dependencies=""/>
      <Unknown index="32" dependencies=""/>
      <Unknown index="33" dependencies=""/>
      <Unknown index="34" dependencies=""/>
    </Outputs>
    <InitialUnknowns>
      <Unknown index="5" dependencies="21 26"/>
      <Unknown index="6" dependencies="22 27"/>
      <Unknown index="7" dependencies="23"/>
      <Unknown index="8" dependencies="24"/>
      <Unknown index="31" dependencies="21"/>
      <Unknown index="32" dependencies="22"/>
      <Unknown index="33" dependencies="23"/>
      <Unknown index="34" dependencies="24"/>
    </InitialUnknowns>
  </ModelStructure>

</fmiModelDescription>

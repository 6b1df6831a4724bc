<Config Version="2">
   <Robot Name="PSM1" NumOfActuator="7" NumOfJoint="7" SN="23874">
      <Actuator ActuatorID="0" AxisID="0" BoardID="6" Type="Revolute">
         <Drive>
            <AmpsToBits Offset="32835" Scale="-5242.88" />
            <BitsToFeedbackAmps Offset="6.25" Scale="-0.000190738" />
            <NmToAmps Scale="0.404089" />
            <MaxCurrent Unit="A" Value="1.340" />
         </Drive>
         <Encoder>
            <BitsToPosSI Scale="-0.00044248" />
            <BitsToDeltaPosSI Offset="0" Scale="-1359.29" />
            <BitsToDeltaT Offset="0" Scale="-1.000" />
            <CountsPerTurn Value="14400" />
         </Encoder>
         <AnalogIn>
            <BitsToVolts Offset="0" Scale="6.86646e-05" />
            <VoltsToPosSI Offset="98.903975" Scale="-43.2022569943" />
         </AnalogIn>
      </Actuator>
      <Actuator ActuatorID="1" AxisID="1" BoardID="6" Type="Revolute">
         <Drive>
            <AmpsToBits Offset="32901" Scale="-5242.88" />
            <BitsToFeedbackAmps Offset="6.25" Scale="-0.000190738" />
            <NmToAmps Scale="0.404089" />
            <MaxCurrent Unit="A" Value="1.340" />
         </Drive>
         <Encoder>
            <BitsToPosSI Scale="-0.00044248" />
            <BitsToDeltaPosSI Offset="0" Scale="-1359.29" />
            <BitsToDeltaT Offset="0" Scale="-1.000" />
            <CountsPerTurn Value="14400" />
         </Encoder>
         <AnalogIn>
            <BitsToVolts Offset="0" Scale="6.86646e-05" />
            <VoltsToPosSI Offset="65.082276" Scale="-28.5349155579" />
         </AnalogIn>
      </Actuator>
      <Actuator ActuatorID="2" AxisID="2" BoardID="6" Type="Prismatic">
         <Drive>
            <AmpsToBits Offset="32760" Scale="5242.88" />
            <BitsToFeedbackAmps Offset="-6.25" Scale="0.000190738" />
            <NmToAmps Scale="0.067828" />
            <MaxCurrent Unit="A" Value="0.670" />
         </Drive>
         <Encoder>
            <BitsToPosSI Scale="0.00129629" />
            <BitsToDeltaPosSI Offset="0" Scale="3982.21" />
            <BitsToDeltaT Offset="0" Scale="-1.000" />
            <CountsPerTurn Value="14400" />
         </Encoder>
         <AnalogIn>
            <BitsToVolts Offset="0" Scale="6.86646e-05" />
            <VoltsToPosSI Offset="-13.889006" Scale="58.9709879425" />
         </AnalogIn>
      </Actuator>
      <Actuator ActuatorID="3" AxisID="3" BoardID="6" Type="Revolute">
         <Drive>
            <AmpsToBits Offset="32744" Scale="-5242.88" />
            <BitsToFeedbackAmps Offset="6.25" Scale="-0.000190738" />
            <NmToAmps Scale="1.949705" />
            <MaxCurrent Unit="A" Value="0.670" />
         </Drive>
         <Encoder>
            <BitsToPosSI Scale="-0.00768574" />
            <BitsToDeltaPosSI Offset="0" Scale="-23610.59" />
            <BitsToDeltaT Offset="0" Scale="-1.000" />
            <CountsPerTurn Value="4000" />
         </Encoder>
         <AnalogIn>
            <BitsToVolts Offset="0" Scale="6.86646e-05" />
            <VoltsToPosSI Offset="174.472031302" Scale="-78.5387236891" />
         </AnalogIn>
      </Actuator>
      <Actuator ActuatorID="4" AxisID="0" BoardID="7" Type="Revolute">
         <Drive>
            <AmpsToBits Offset="32858" Scale="-5242.88" />
            <BitsToFeedbackAmps Offset="6.25" Scale="-0.000190738" />
            <NmToAmps Scale="1.949705" />
            <MaxCurrent Unit="A" Value="0.670" />
         </Drive>
         <Encoder>
            <BitsToPosSI Scale="-0.00768574" />
            <BitsToDeltaPosSI Offset="0" Scale="-23610.59" />
            <BitsToDeltaT Offset="0" Scale="-1.000" />
            <CountsPerTurn Value="4000" />
         </Encoder>
         <AnalogIn>
            <BitsToVolts Offset="0" Scale="6.86646e-05" />
            <VoltsToPosSI Offset="177.872525093" Scale="-78.2674253196" />
         </AnalogIn>
      </Actuator>
      <Actuator ActuatorID="5" AxisID="1" BoardID="7" Type="Revolute">
         <Drive>
            <AmpsToBits Offset="32891" Scale="5242.88" />
            <BitsToFeedbackAmps Offset="-6.25" Scale="0.000190738" />
            <NmToAmps Scale="1.949705" />
            <MaxCurrent Unit="A" Value="0.670" />
         </Drive>
         <Encoder>
            <BitsToPosSI Scale="0.00768574" />
            <BitsToDeltaPosSI Offset="0" Scale="23610.59" />
            <BitsToDeltaT Offset="0" Scale="-1.000" />
            <CountsPerTurn Value="4000" />
         </Encoder>
         <AnalogIn>
            <BitsToVolts Offset="0" Scale="6.86646e-05" />
            <VoltsToPosSI Offset="177.688067136" Scale="-79.0943641532" />
         </AnalogIn>
      </Actuator>
      <Actuator ActuatorID="6" AxisID="2" BoardID="7" Type="Revolute">
         <Drive>
            <AmpsToBits Offset="32840" Scale="5242.88" />
            <BitsToFeedbackAmps Offset="-6.25" Scale="0.000190738" />
            <NmToAmps Scale="1.949705" />
            <MaxCurrent Unit="A" Value="0.670" />
         </Drive>
         <Encoder>
            <BitsToPosSI Scale="0.00768574" />
            <BitsToDeltaPosSI Offset="0" Scale="23610.59" />
            <BitsToDeltaT Offset="0" Scale="-1.000" />
            <CountsPerTurn Value="4000" />
         </Encoder>
         <AnalogIn>
            <BitsToVolts Offset="0" Scale="6.86646e-05" />
            <VoltsToPosSI Offset="179.443496656" Scale="-78.8924577611" />
         </AnalogIn>
      </Actuator>
      <Potentiometers Position="Actuators" />
      <Coupling Value="1">
         <ActuatorToJointPosition>
            <Row Val="1.0000 0.0000 0.0000 0.0000 0.0000 0.0000 0.0000" />
            <Row Val="0.0000 1.0000 0.0000 0.0000 0.0000 0.0000 0.0000" />
            <Row Val="0.0000 0.0000 1.0000 0.0000 0.0000 0.0000 0.0000" />
            <Row Val="0.0000 0.0000 0.0000 -1.5632 0.0000 0.0000 0.0000" />
            <Row Val="0.0000 0.0000 0.0000 0.0000 1.0186 0.0000 0.0000" />
            <Row Val="0.0000 0.0000 0.0000 0.0000 -0.8306 0.6089 0.6089" />
            <Row Val="0.0000 0.0000 0.0000 0.0000 0.0000 -1.2177 1.2177" />
         </ActuatorToJointPosition>
         <JointToActuatorPosition>
            <Row Val="1.0000 0.0000 0.0000 0.0000 0.0000 0.0000 0.0000" />
            <Row Val="0.0000 1.0000 0.0000 0.0000 0.0000 0.0000 0.0000" />
            <Row Val="0.0000 0.0000 1.0000 0.0000 0.0000 0.0000 0.0000" />
            <Row Val="0.0000 0.0000 0.0000 -0.6397 0.0000 0.0000 0.0000" />
            <Row Val="0.0000 0.0000 0.0000 0.0000 0.9817 0.0000 0.0000" />
            <Row Val="0.0000 0.0000 0.0000 0.0000 0.6696 0.8212 -0.4106" />
            <Row Val="0.0000 0.0000 0.0000 0.0000 0.6696 0.8212 0.4106" />
         </JointToActuatorPosition>
         <ActuatorToJointTorque>
            <Row Val="1.0000 0.0000 0.0000 0.0000 0.0000 0.0000 0.0000" />
            <Row Val="0.0000 1.0000 0.0000 0.0000 0.0000 0.0000 0.0000" />
            <Row Val="0.0000 0.0000 1.0000 0.0000 0.0000 0.0000 0.0000" />
            <Row Val="0.0000 0.0000 0.0000 -0.6397 0.0000 0.0000 0.0000" />
            <Row Val="0.0000 0.0000 0.0000 0.0000 0.9817 0.6696 0.6696" />
            <Row Val="0.0000 0.0000 0.0000 0.0000 0.0000 0.8212 0.8212" />
            <Row Val="0.0000 0.0000 0.0000 0.0000 0.0000 -0.4106 0.4106" />
         </ActuatorToJointTorque>
         <JointToActuatorTorque>
            <Row Val="1.0000 0.0000 0.0000 0.0000 0.0000 0.0000 0.0000" />
            <Row Val="0.0000 1.0000 0.0000 0.0000 0.0000 0.0000 0.0000" />
            <Row Val="0.0000 0.0000 1.0000 0.0000 0.0000 0.0000 0.0000" />
            <Row Val="0.0000 0.0000 0.0000 -1.5632 0.0000 0.0000 0.0000" />
            <Row Val="0.0000 0.0000 0.0000 0.0000 1.0186 -0.8306 0.0000" />
            <Row Val="0.0000 0.0000 0.0000 0.0000 0.0000 0.6089 -1.2177" />
            <Row Val="0.0000 0.0000 0.0000 0.0000 0.0000 0.6089 1.2177" />
         </JointToActuatorTorque>
      </Coupling>
   </Robot>
   <DigitalIn BitID="0" BoardID="6" Debounce="0.2" Name="PSM1-SUJClutch" Pressed="1" Trigger="all" />
   <DigitalIn BitID="1" BoardID="6" Debounce="0" Name="PSM1-D01" Pressed="0" Trigger="all" />
   <DigitalIn BitID="2" BoardID="6" Debounce="0.2" Name="PSM1-ManipClutch" Pressed="1" Trigger="all" />
   <DigitalIn BitID="3" BoardID="6" Debounce="0" Name="PSM1-D03" Pressed="0" Trigger="all" />
   <DigitalIn BitID="4" BoardID="6" Debounce="0" Name="PSM1-D10" Pressed="0" Trigger="all" />
   <DigitalIn BitID="5" BoardID="6" Debounce="0" Name="PSM1-D11" Pressed="0" Trigger="all" />
   <DigitalIn BitID="6" BoardID="6" Debounce="0" Name="PSM1-D12" Pressed="0" Trigger="all" />
   <DigitalIn BitID="7" BoardID="6" Debounce="0" Name="PSM1-D13" Pressed="0" Trigger="all" />
   <DigitalIn BitID="8" BoardID="6" Debounce="0" Name="PSM1-D20" Pressed="0" Trigger="all" />
   <DigitalIn BitID="9" BoardID="6" Debounce="0" Name="PSM1-D21" Pressed="0" Trigger="all" />
   <DigitalIn BitID="10" BoardID="6" Debounce="0" Name="PSM1-D22" Pressed="0" Trigger="all" />
   <DigitalIn BitID="11" BoardID="6" Debounce="0" Name="PSM1-D23" Pressed="0" Trigger="all" />
   <DigitalIn BitID="0" BoardID="7" Debounce="0" Name="PSM1-D30" Pressed="0" Trigger="all" />
   <DigitalIn BitID="1" BoardID="7" Debounce="0" Name="PSM1-D31" Pressed="0" Trigger="all" />
   <DigitalIn BitID="2" BoardID="7" Debounce="0" Name="PSM1-D32" Pressed="0" Trigger="all" />
   <DigitalIn BitID="3" BoardID="7" Debounce="0" Name="PSM1-D33" Pressed="0" Trigger="all" />
   <DigitalIn BitID="4" BoardID="7" Debounce="0" Name="PSM1-D40" Pressed="0" Trigger="all" />
   <DigitalIn BitID="5" BoardID="7" Debounce="0" Name="PSM1-D41" Pressed="0" Trigger="all" />
   <DigitalIn BitID="6" BoardID="7" Debounce="0" Name="PSM1-D42" Pressed="0" Trigger="all" />
   <DigitalIn BitID="7" BoardID="7" Debounce="1.5" Name="PSM1-Tool" Pressed="1" Trigger="all" />
   <DigitalIn BitID="8" BoardID="7" Debounce="0" Name="PSM1-D50" Pressed="0" Trigger="all" />
   <DigitalIn BitID="9" BoardID="7" Debounce="0" Name="PSM1-D51" Pressed="0" Trigger="all" />
   <DigitalIn BitID="10" BoardID="7" Debounce="1.5" Name="PSM1-Adapter" Pressed="1" Trigger="all" />
   <DigitalIn BitID="11" BoardID="7" Debounce="0" Name="PSM1-D53" Pressed="0" Trigger="all" />
</Config>
<Config Version="5">
   <Robot Name="PSM3" HardwareVersion="QLA1" NumOfActuator="7" NumOfJoint="7" SN="28613">
      <Actuator ActuatorID="0" AxisID="0" BoardID="10" Type="Revolute">
         <Drive>
            <AmpsToBits Offset="32919" Scale="-5242.88" />
            <BitsToFeedbackAmps Offset="6.263990" Scale="-0.000190738" />
            <NmToAmps Scale="0.404089" />
            <MaxCurrent Unit="A" Value="1.340" />
         </Drive>
         <Encoder VelocitySource="FIRMWARE">
            <BitsToPosSI Scale="-0.00044248" Unit="deg" />
            <PositionLimitsSoft Lower="-91.0" Upper="91.0" Unit="deg" />
         </Encoder>
         <AnalogIn>
            <BitsToVolts Offset="0" Scale="6.86656e-05" />
            <VoltsToPosSI Offset="98.330387" Scale="-43.5732074941006" Unit="deg" />
         </AnalogIn>
      </Actuator>
      <Actuator ActuatorID="1" AxisID="1" BoardID="10" Type="Revolute">
         <Drive>
            <AmpsToBits Offset="32845" Scale="-5242.88" />
            <BitsToFeedbackAmps Offset="6.256487" Scale="-0.000190738" />
            <NmToAmps Scale="0.404089" />
            <MaxCurrent Unit="A" Value="1.340" />
         </Drive>
         <Encoder VelocitySource="FIRMWARE">
            <BitsToPosSI Scale="-0.00044248" Unit="deg" />
            <PositionLimitsSoft Lower="-53.0" Upper="53.0" Unit="deg" />
         </Encoder>
         <AnalogIn>
            <BitsToVolts Offset="0" Scale="6.86656e-05" />
            <VoltsToPosSI Offset="64.964361" Scale="-28.681326490028912" Unit="deg" />
         </AnalogIn>
      </Actuator>
      <Actuator ActuatorID="2" AxisID="2" BoardID="10" Type="Prismatic">
         <Drive>
            <AmpsToBits Offset="32956" Scale="5242.88" />
            <BitsToFeedbackAmps Offset="-6.278357" Scale="0.000190738" />
            <NmToAmps Scale="0.067828" />
            <MaxCurrent Unit="A" Value="0.670" />
         </Drive>
         <Encoder VelocitySource="FIRMWARE">
            <BitsToPosSI Scale="0.00129629" Unit="mm" />
            <PositionLimitsSoft Lower="0.0" Upper="240.0" Unit="mm" />
         </Encoder>
         <AnalogIn>
            <BitsToVolts Offset="0" Scale="6.86656e-05" />
            <VoltsToPosSI Offset="-8.229006" Scale="59.31517563515912" Unit="mm" />
         </AnalogIn>
      </Actuator>
      <Actuator ActuatorID="3" AxisID="3" BoardID="10" Type="Revolute">
         <Drive>
            <AmpsToBits Offset="32834" Scale="-5242.88" />
            <BitsToFeedbackAmps Offset="6.260060" Scale="-0.000190738" />
            <NmToAmps Scale="1.949705" />
            <MaxCurrent Unit="A" Value="0.670" />
         </Drive>
         <Encoder VelocitySource="FIRMWARE">
            <BitsToPosSI Scale="-0.00768574" Unit="deg" />
            <PositionLimitsSoft Lower="-174.0" Upper="174.0" Unit="deg" />
         </Encoder>
         <AnalogIn>
            <BitsToVolts Offset="0" Scale="6.86656e-05" />
            <VoltsToPosSI Offset="176.568044337" Scale="-78.52538229289587" Unit="deg" />
         </AnalogIn>
      </Actuator>
      <Actuator ActuatorID="4" AxisID="0" BoardID="11" Type="Revolute">
         <Drive>
            <AmpsToBits Offset="32919" Scale="-5242.88" />
            <BitsToFeedbackAmps Offset="6.235035" Scale="-0.000190738" />
            <NmToAmps Scale="1.949705" />
            <MaxCurrent Unit="A" Value="0.670" />
         </Drive>
         <Encoder VelocitySource="FIRMWARE">
            <BitsToPosSI Scale="-0.00768574" Unit="deg" />
            <PositionLimitsSoft Lower="-174.0" Upper="174.0" Unit="deg" />
         </Encoder>
         <AnalogIn>
            <BitsToVolts Offset="0" Scale="6.86656e-05" />
            <VoltsToPosSI Offset="176.103605183" Scale="-78.555617380107" Unit="deg" />
         </AnalogIn>
      </Actuator>
      <Actuator ActuatorID="5" AxisID="1" BoardID="11" Type="Revolute">
         <Drive>
            <AmpsToBits Offset="32971" Scale="5242.88" />
            <BitsToFeedbackAmps Offset="-6.284587" Scale="0.000190738" />
            <NmToAmps Scale="1.949705" />
            <MaxCurrent Unit="A" Value="0.670" />
         </Drive>
         <Encoder VelocitySource="FIRMWARE">
            <BitsToPosSI Scale="0.00768574" Unit="deg" />
            <PositionLimitsSoft Lower="-174.0" Upper="174.0" Unit="deg" />
         </Encoder>
         <AnalogIn>
            <BitsToVolts Offset="0" Scale="6.86656e-05" />
            <VoltsToPosSI Offset="179.443625817" Scale="-78.78406026077036" Unit="deg" />
         </AnalogIn>
      </Actuator>
      <Actuator ActuatorID="6" AxisID="2" BoardID="11" Type="Revolute">
         <Drive>
            <AmpsToBits Offset="32922" Scale="5242.88" />
            <BitsToFeedbackAmps Offset="-6.262921" Scale="0.000190738" />
            <NmToAmps Scale="1.949705" />
            <MaxCurrent Unit="A" Value="0.670" />
         </Drive>
         <Encoder VelocitySource="FIRMWARE">
            <BitsToPosSI Scale="0.00768574" Unit="deg" />
            <PositionLimitsSoft Lower="-174.0" Upper="174.0" Unit="deg" />
         </Encoder>
         <AnalogIn>
            <BitsToVolts Offset="0" Scale="6.86656e-05" />
            <VoltsToPosSI Offset="176.107714619" Scale="-78.6419991028815" Unit="deg" />
         </AnalogIn>
      </Actuator>
      <Potentiometers Position="Actuators">
        <Tolerance Axis="0" Distance="5.0" Latency="0.01" Unit="deg" />
        <Tolerance Axis="1" Distance="5.0" Latency="0.01" Unit="deg" />
        <Tolerance Axis="2" Distance="5.0" Latency="0.01" Unit="mm" />
        <Tolerance Axis="3" Distance="5.0" Latency="0.01" Unit="deg" />
        <Tolerance Axis="4" Distance="5.0" Latency="0.01" Unit="deg" />
        <Tolerance Axis="5" Distance="5.0" Latency="0.01" Unit="deg" />
        <Tolerance Axis="6" Distance="5.0" Latency="0.01" Unit="deg" />
      </Potentiometers>
   </Robot>
   <DigitalIn BitID="0" BoardID="10" Debounce="0.2" Name="PSM3-SUJClutch" Pressed="1" Trigger="all" />
   <DigitalIn BitID="2" BoardID="10" Debounce="0.2" Name="PSM3-ManipClutch" Pressed="1" Trigger="all" />
   <DigitalIn BitID="7" BoardID="11" Debounce="1.5" Name="PSM3-Tool" Pressed="1" Trigger="all" />
   <DigitalIn BitID="10" BoardID="11" Debounce="1.5" Name="PSM3-Adapter" Pressed="1" Trigger="all" />
   <DallasChip BoardID="11" Name="PSM3-Dallas" />
</Config>
<Config Version="5">
   <Robot Name="PSM2" HardwareVersion="QLA1" NumOfActuator="7" NumOfJoint="7" SN="27374">
      <Actuator ActuatorID="0" AxisID="0" BoardID="8" Type="Revolute">
         <Drive>
            <AmpsToBits Offset="32819" Scale="-5242.88" />
            <BitsToFeedbackAmps Offset="6.254339" Scale="-0.000190738" />
            <NmToAmps Scale="0.404089" />
            <MaxCurrent Unit="A" Value="1.340" />
         </Drive>
         <Encoder VelocitySource="FIRMWARE">
            <BitsToPosSI Scale="-0.00044248" Unit="deg" />
            <PositionLimitsSoft Lower="-91.0" Upper="91.0" Unit="deg" />
         </Encoder>
         <AnalogIn>
            <BitsToVolts Offset="0" Scale="6.86646e-05" />
            <VoltsToPosSI Offset="99.441352" Scale="-43.4924193012" Unit="deg" />
         </AnalogIn>
      </Actuator>
      <Actuator ActuatorID="1" AxisID="1" BoardID="8" Type="Revolute">
         <Drive>
            <AmpsToBits Offset="32825" Scale="-5242.88" />
            <BitsToFeedbackAmps Offset="6.261996" Scale="-0.000190738" />
            <NmToAmps Scale="0.404089" />
            <MaxCurrent Unit="A" Value="1.340" />
         </Drive>
         <Encoder VelocitySource="FIRMWARE">
            <BitsToPosSI Scale="-0.00044248" Unit="deg" />
            <PositionLimitsSoft Lower="-53.0" Upper="53.0" Unit="deg" />
         </Encoder>
         <AnalogIn>
            <BitsToVolts Offset="0" Scale="6.86646e-05" />
            <VoltsToPosSI Offset="68.032665" Scale="-28.6993050863" Unit="deg" />
         </AnalogIn>
      </Actuator>
      <Actuator ActuatorID="2" AxisID="2" BoardID="8" Type="Prismatic">
         <Drive>
            <AmpsToBits Offset="32857" Scale="5242.88" />
            <BitsToFeedbackAmps Offset="-6.251225" Scale="0.000190738" />
            <NmToAmps Scale="0.067828" />
            <MaxCurrent Unit="A" Value="0.670" />
         </Drive>
         <Encoder VelocitySource="FIRMWARE">
            <BitsToPosSI Scale="0.00129629" Unit="mm" />
            <PositionLimitsSoft Lower="0.0" Upper="240.0" Unit="mm" />
         </Encoder>
         <AnalogIn>
            <BitsToVolts Offset="0" Scale="6.86646e-05" />
            <VoltsToPosSI Offset="-7.342446535398512" Scale="59.4861164146" Unit="mm" />
         </AnalogIn>
      </Actuator>
      <Actuator ActuatorID="3" AxisID="3" BoardID="8" Type="Revolute">
         <Drive>
            <AmpsToBits Offset="32841" Scale="-5242.88" />
            <BitsToFeedbackAmps Offset="6.237791" Scale="-0.000190738" />
            <NmToAmps Scale="1.949705" />
            <MaxCurrent Unit="A" Value="0.670" />
         </Drive>
         <Encoder VelocitySource="FIRMWARE">
            <BitsToPosSI Scale="-0.00768574" Unit="deg" />
            <PositionLimitsSoft Lower="-174.0" Upper="174.0" Unit="deg" />
         </Encoder>
         <AnalogIn>
            <BitsToVolts Offset="0" Scale="6.86646e-05" />
            <VoltsToPosSI Offset="177.9820027531305" Scale="-78.6271130108" Unit="deg" />
         </AnalogIn>
      </Actuator>
      <Actuator ActuatorID="4" AxisID="0" BoardID="9" Type="Revolute">
         <Drive>
            <AmpsToBits Offset="32938" Scale="-5242.88" />
            <BitsToFeedbackAmps Offset="6.288517" Scale="-0.000190738" />
            <NmToAmps Scale="1.949705" />
            <MaxCurrent Unit="A" Value="0.670" />
         </Drive>
         <Encoder VelocitySource="FIRMWARE">
            <BitsToPosSI Scale="-0.00768574" Unit="deg" />
            <PositionLimitsSoft Lower="-174.0" Upper="174.0" Unit="deg" />
         </Encoder>
         <AnalogIn>
            <BitsToVolts Offset="0" Scale="6.86646e-05" />
            <VoltsToPosSI Offset="177.49610591699079" Scale="-78.2551521199" Unit="deg" />
         </AnalogIn>
      </Actuator>
      <Actuator ActuatorID="5" AxisID="1" BoardID="9" Type="Revolute">
         <Drive>
            <AmpsToBits Offset="33015" Scale="5242.88" />
            <BitsToFeedbackAmps Offset="-6.281968" Scale="0.000190738" />
            <NmToAmps Scale="1.949705" />
            <MaxCurrent Unit="A" Value="0.670" />
         </Drive>
         <Encoder VelocitySource="FIRMWARE">
            <BitsToPosSI Scale="0.00768574" Unit="deg" />
            <PositionLimitsSoft Lower="-174.0" Upper="174.0" Unit="deg" />
         </Encoder>
         <AnalogIn>
            <BitsToVolts Offset="0" Scale="6.86646e-05" />
            <VoltsToPosSI Offset="176.02687649865544" Scale="-78.6887133955" Unit="deg" />
         </AnalogIn>
      </Actuator>
      <Actuator ActuatorID="6" AxisID="2" BoardID="9" Type="Revolute">
         <Drive>
            <AmpsToBits Offset="33149" Scale="5242.88" />
            <BitsToFeedbackAmps Offset="-6.302468" Scale="0.000190738" />
            <NmToAmps Scale="1.949705" />
            <MaxCurrent Unit="A" Value="0.670" />
         </Drive>
         <Encoder VelocitySource="FIRMWARE">
            <BitsToPosSI Scale="0.00768574" Unit="deg" />
            <PositionLimitsSoft Lower="-174.0" Upper="174.0" Unit="deg" />
         </Encoder>
         <AnalogIn>
            <BitsToVolts Offset="0" Scale="6.86646e-05" />
            <VoltsToPosSI Offset="180.11576354949145" Scale="-79.2829883053" Unit="deg" />
         </AnalogIn>
      </Actuator>
      <Potentiometers Position="Actuators">
         <Tolerance Axis="0" Distance="5.00" Latency="0.01" Unit="deg" />
         <Tolerance Axis="1" Distance="5.00" Latency="0.01" Unit="deg" />
         <Tolerance Axis="2" Distance="5.00" Latency="0.01" Unit="mm" />
         <Tolerance Axis="3" Distance="10.00" Latency="0.1" Unit="deg" />
         <Tolerance Axis="4" Distance="10.00" Latency="0.1" Unit="deg" />
         <Tolerance Axis="5" Distance="10.00" Latency="0.1" Unit="deg" />
         <Tolerance Axis="6" Distance="10.00" Latency="0.1" Unit="deg" />
      </Potentiometers>
   </Robot>
   <DigitalIn BitID="0" BoardID="8" Debounce="0.2" Name="PSM2-SUJClutch" Pressed="1" Trigger="all" />
   <DigitalIn BitID="2" BoardID="8" Debounce="0.2" Name="PSM2-ManipClutch" Pressed="1" Trigger="all" />
   <DigitalIn BitID="7" BoardID="9" Debounce="1.5" Name="PSM2-Tool" Pressed="1" Trigger="all" />
   <DigitalIn BitID="10" BoardID="9" Debounce="1.5" Name="PSM2-Adapter" Pressed="1" Trigger="all" />
   <DallasChip BoardID="9" Name="PSM2-Dallas" />
</Config>

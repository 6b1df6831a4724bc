<Config Version="4">
   <Robot Name="PSM1" NumOfActuator="7" NumOfJoint="7" SN="27110">
      <Actuator ActuatorID="0" AxisID="0" BoardID="6" Type="Revolute">
         <Drive>
            <AmpsToBits Offset="33007" Scale="-5242.88" />
            <BitsToFeedbackAmps Offset="6.272929" Scale="-0.000190738" />
            <NmToAmps Scale="0.404089" />
            <MaxCurrent Unit="A" Value="1.340" />
         </Drive>
         <Encoder>
            <BitsToPosSI Scale="-0.00044248" Unit="deg" />
         </Encoder>
         <AnalogIn>
            <BitsToVolts Offset="0" Scale="6.86646e-05" />
            <VoltsToPosSI Offset="99.717804" Scale="-44.589867" Unit="deg" />
         </AnalogIn>
      </Actuator>
      <Actuator ActuatorID="1" AxisID="1" BoardID="6" Type="Revolute">
         <Drive>
            <AmpsToBits Offset="33046" Scale="-5242.88" />
            <BitsToFeedbackAmps Offset="6.303320" Scale="-0.000190738" />
            <NmToAmps Scale="0.404089" />
            <MaxCurrent Unit="A" Value="1.340" />
         </Drive>
         <Encoder>
            <BitsToPosSI Scale="-0.00044248" Unit="deg" />
         </Encoder>
         <AnalogIn>
            <BitsToVolts Offset="0" Scale="6.86646e-05" />
            <VoltsToPosSI Offset="64.965049" Scale="-29.205059" Unit="deg" />
         </AnalogIn>
      </Actuator>
      <Actuator ActuatorID="2" AxisID="2" BoardID="6" Type="Prismatic">
         <Drive>
            <AmpsToBits Offset="32908" Scale="5242.88" />
            <BitsToFeedbackAmps Offset="-6.270598" Scale="0.000190738" />
            <NmToAmps Scale="0.067828" />
            <MaxCurrent Unit="A" Value="0.670" />
         </Drive>
         <Encoder>
            <BitsToPosSI Scale="0.00129629" Unit="mm" />
         </Encoder>
         <AnalogIn>
            <BitsToVolts Offset="0" Scale="6.86646e-05" />
            <VoltsToPosSI Offset="-14.715006" Scale="60.074692" Unit="mm" />
         </AnalogIn>
      </Actuator>
      <Actuator ActuatorID="3" AxisID="3" BoardID="6" Type="Revolute">
         <Drive>
            <AmpsToBits Offset="32726" Scale="-5242.88" />
            <BitsToFeedbackAmps Offset="6.225224" Scale="-0.000190738" />
            <NmToAmps Scale="1.949705" />
            <MaxCurrent Unit="A" Value="0.670" />
         </Drive>
         <Encoder>
            <BitsToPosSI Scale="-0.00768574" Unit="deg" />
         </Encoder>
         <AnalogIn>
            <BitsToVolts Offset="0" Scale="6.86646e-05" />
            <VoltsToPosSI Offset="177.6539132125776" Scale="-78.697205" Unit="deg" />
         </AnalogIn>
      </Actuator>
      <Actuator ActuatorID="4" AxisID="0" BoardID="7" Type="Revolute">
         <Drive>
            <AmpsToBits Offset="32892" Scale="-5242.88" />
            <BitsToFeedbackAmps Offset="6.261659" Scale="-0.000190738" />
            <NmToAmps Scale="1.949705" />
            <MaxCurrent Unit="A" Value="0.670" />
         </Drive>
         <Encoder>
            <BitsToPosSI Scale="-0.00768574" Unit="deg" />
         </Encoder>
         <AnalogIn>
            <BitsToVolts Offset="0" Scale="6.86646e-05" />
            <VoltsToPosSI Offset="174.15063717169662" Scale="-77.341255" Unit="deg" />
         </AnalogIn>
      </Actuator>
      <Actuator ActuatorID="5" AxisID="1" BoardID="7" Type="Revolute">
         <Drive>
            <AmpsToBits Offset="32796" Scale="5242.88" />
            <BitsToFeedbackAmps Offset="-6.265428" Scale="0.000190738" />
            <NmToAmps Scale="1.949705" />
            <MaxCurrent Unit="A" Value="0.670" />
         </Drive>
         <Encoder>
            <BitsToPosSI Scale="0.00768574" Unit="deg" />
         </Encoder>
         <AnalogIn>
            <BitsToVolts Offset="0" Scale="6.86646e-05" />
            <VoltsToPosSI Offset="173.82359932315245" Scale="-77.602015" Unit="deg" />
         </AnalogIn>
      </Actuator>
      <Actuator ActuatorID="6" AxisID="2" BoardID="7" Type="Revolute">
         <Drive>
            <AmpsToBits Offset="32936" Scale="5242.88" />
            <BitsToFeedbackAmps Offset="-6.280994" Scale="0.000190738" />
            <NmToAmps Scale="1.949705" />
            <MaxCurrent Unit="A" Value="0.670" />
         </Drive>
         <Encoder>
            <BitsToPosSI Scale="0.00768574" Unit="deg" />
         </Encoder>
         <AnalogIn>
            <BitsToVolts Offset="0" Scale="6.86646e-05" />
            <VoltsToPosSI Offset="174.1746217776144" Scale="-78.436445" Unit="deg" />
         </AnalogIn>
      </Actuator>
      <Potentiometers Position="Actuators">
         <Tolerance Axis="0" Distance="5.00" Latency="0.01" Unit="deg" />
         <Tolerance Axis="1" Distance="5.00" Latency="0.01" Unit="deg" />
         <Tolerance Axis="2" Distance="5.00" Latency="0.01" Unit="mm" />
         <Tolerance Axis="3" Distance="10.00" Latency="2.00" Unit="deg" />
         <Tolerance Axis="4" Distance="5.00" Latency="0.01" Unit="deg" />
         <Tolerance Axis="5" Distance="5.00" Latency="0.01" Unit="deg" />
         <Tolerance Axis="6" Distance="5.00" Latency="0.50" Unit="deg" />
      </Potentiometers>
   </Robot>
   <DigitalIn BitID="0" BoardID="6" Debounce="0.2" Name="PSM1-SUJClutch" Pressed="1" Trigger="all" />
   <DigitalIn BitID="2" BoardID="6" Debounce="0.2" Name="PSM1-ManipClutch" Pressed="1" Trigger="all" />
   <DigitalIn BitID="7" BoardID="7" Debounce="1.5" Name="PSM1-Tool" Pressed="1" Trigger="all" />
   <DigitalIn BitID="10" BoardID="7" Debounce="1.5" Name="PSM1-Adapter" Pressed="1" Trigger="all" />
   <DallasChip BoardID="7" Name="PSM1-Dallas" />
</Config>

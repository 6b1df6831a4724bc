<Config Version="4">
   <Robot Name="PSM2" NumOfActuator="7" NumOfJoint="7" SN="28060">
      <Actuator ActuatorID="0" AxisID="0" BoardID="8" Type="Revolute">
         <Drive>
            <AmpsToBits Offset="32942" Scale="-5242.88" />
            <BitsToFeedbackAmps Offset="6.246695" Scale="-0.000190738" />
            <NmToAmps Scale="0.404089" />
            <MaxCurrent Unit="A" Value="1.340" />
         </Drive>
         <Encoder>
            <BitsToPosSI Scale="-0.00044248" Unit="deg"/>
            <BitsToDeltaPosSI Offset="0" Scale="-1359.29" />
            <BitsToDeltaT Offset="0" Scale="-1.000" />
            <CountsPerTurn Value="14400" />
         </Encoder>
         <AnalogIn>
            <BitsToVolts Offset="0" Scale="6.86646e-05" />
            <VoltsToPosSI Offset="100.089997" Scale="-43.659416269" Unit="deg"/>
         </AnalogIn>
      </Actuator>
      <Actuator ActuatorID="1" AxisID="1" BoardID="8" Type="Revolute">
         <Drive>
            <AmpsToBits Offset="32781" Scale="-5242.88" />
            <BitsToFeedbackAmps Offset="6.254180" Scale="-0.000190738" />
            <NmToAmps Scale="0.404089" />
            <MaxCurrent Unit="A" Value="1.340" />
         </Drive>
         <Encoder>
            <BitsToPosSI Scale="-0.00044248" Unit="deg"/>
            <BitsToDeltaPosSI Offset="0" Scale="-1359.29" />
            <BitsToDeltaT Offset="0" Scale="-1.000" />
            <CountsPerTurn Value="14400" />
         </Encoder>
         <AnalogIn>
            <BitsToVolts Offset="0" Scale="6.86646e-05" />
            <VoltsToPosSI Offset="65.030710" Scale="-28.6502589741" Unit="deg"/>
         </AnalogIn>
      </Actuator>
      <Actuator ActuatorID="2" AxisID="2" BoardID="8" Type="Prismatic">
         <Drive>
            <AmpsToBits Offset="32819" Scale="5242.88" />
            <BitsToFeedbackAmps Offset="-6.240965" Scale="0.000190738" />
            <NmToAmps Scale="0.067828" />
            <MaxCurrent Unit="A" Value="0.670" />
         </Drive>
         <Encoder>
            <BitsToPosSI Scale="0.00129629" Unit="mm"/>
            <BitsToDeltaPosSI Offset="0" Scale="3982.21" />
            <BitsToDeltaT Offset="0" Scale="-1.000" />
            <CountsPerTurn Value="14400" />
         </Encoder>
         <AnalogIn>
            <BitsToVolts Offset="0" Scale="6.86646e-05" />
            <VoltsToPosSI Offset="-15.768007" Scale="59.0316580679" Unit="mm"/>
         </AnalogIn>
      </Actuator>
      <Actuator ActuatorID="3" AxisID="3" BoardID="8" Type="Revolute">
         <Drive>
            <AmpsToBits Offset="32863" Scale="-5242.88" />
            <BitsToFeedbackAmps Offset="6.234750" Scale="-0.000190738" />
            <NmToAmps Scale="1.949705" />
            <MaxCurrent Unit="A" Value="0.670" />
         </Drive>
         <Encoder>
            <BitsToPosSI Scale="-0.00768574" Unit="deg"/>
            <BitsToDeltaPosSI Offset="0" Scale="-23610.59" />
            <BitsToDeltaT Offset="0" Scale="-1.000" />
            <CountsPerTurn Value="4000" />
         </Encoder>
         <AnalogIn>
            <BitsToVolts Offset="0" Scale="6.86646e-05" />
            <VoltsToPosSI Offset="174.664296411" Scale="-78.1280056969" Unit="deg"/>
         </AnalogIn>
      </Actuator>
      <Actuator ActuatorID="4" AxisID="0" BoardID="9" Type="Revolute">
         <Drive>
            <AmpsToBits Offset="32816" Scale="-5242.88" />
            <BitsToFeedbackAmps Offset="6.254100" Scale="-0.000190738" />
            <NmToAmps Scale="1.949705" />
            <MaxCurrent Unit="A" Value="0.670" />
         </Drive>
         <Encoder>
            <BitsToPosSI Scale="-0.00768574" Unit="deg"/>
            <BitsToDeltaPosSI Offset="0" Scale="-23610.59" />
            <BitsToDeltaT Offset="0" Scale="-1.000" />
            <CountsPerTurn Value="4000" />
         </Encoder>
         <AnalogIn>
            <BitsToVolts Offset="0" Scale="6.86646e-05" />
            <VoltsToPosSI Offset="176.268881083" Scale="-78.4365773162" Unit="deg"/>
         </AnalogIn>
      </Actuator>
      <Actuator ActuatorID="5" AxisID="1" BoardID="9" Type="Revolute">
         <Drive>
            <AmpsToBits Offset="32872" Scale="5242.88" />
            <BitsToFeedbackAmps Offset="-6.251253" Scale="0.000190738" />
            <NmToAmps Scale="1.949705" />
            <MaxCurrent Unit="A" Value="0.670" />
         </Drive>
         <Encoder>
            <BitsToPosSI Scale="0.00768574" Unit="deg"/>
            <BitsToDeltaPosSI Offset="0" Scale="23610.59" />
            <BitsToDeltaT Offset="0" Scale="-1.000" />
            <CountsPerTurn Value="4000" />
         </Encoder>
         <AnalogIn>
            <BitsToVolts Offset="0" Scale="6.86646e-05" />
            <VoltsToPosSI Offset="175.934960075" Scale="-77.8907312552" Unit="deg"/>
         </AnalogIn>
      </Actuator>
      <Actuator ActuatorID="6" AxisID="2" BoardID="9" Type="Revolute">
         <Drive>
            <AmpsToBits Offset="32894" Scale="5242.88" />
            <BitsToFeedbackAmps Offset="-6.240563" Scale="0.000190738" />
            <NmToAmps Scale="1.949705" />
            <MaxCurrent Unit="A" Value="0.670" />
         </Drive>
         <Encoder>
            <BitsToPosSI Scale="0.00768574" Unit="deg"/>
            <BitsToDeltaPosSI Offset="0" Scale="23610.59" />
            <BitsToDeltaT Offset="0" Scale="-1.000" />
            <CountsPerTurn Value="4000" />
         </Encoder>
         <AnalogIn>
            <BitsToVolts Offset="0" Scale="6.86646e-05" />
            <VoltsToPosSI Offset="176.070953356" Scale="-78.605002563" Unit="deg"/>
         </AnalogIn>
      </Actuator>
      <Potentiometers Position="Actuators">
         <Tolerance Axis="0" Distance="5.00" Latency="0.01" Unit="deg" />
         <Tolerance Axis="1" Distance="5.00" Latency="0.01" Unit="deg" />
         <Tolerance Axis="2" Distance="5.00" Latency="0.01" Unit="mm" />
         <Tolerance Axis="3" Distance="5.00" Latency="0.16" Unit="deg" />
         <Tolerance Axis="4" Distance="5.00" Latency="0.16" Unit="deg" />
         <Tolerance Axis="5" Distance="7.00" Latency="1.6" Unit="deg" />
         <Tolerance Axis="6" Distance="7.00" Latency="0.8" Unit="deg" />
      </Potentiometers>
   </Robot>
   <DigitalIn BitID="0" BoardID="8" Debounce="0.2" Name="PSM2-SUJClutch" Pressed="1" Trigger="all" />
   <DigitalIn BitID="2" BoardID="8" Debounce="0.2" Name="PSM2-ManipClutch" Pressed="1" Trigger="all" />
   <DigitalIn BitID="7" BoardID="9" Debounce="1.5" Name="PSM2-Tool" Pressed="1" Trigger="all" />
   <DigitalIn BitID="10" BoardID="9" Debounce="1.5" Name="PSM2-Adapter" Pressed="1" Trigger="all" />
<DallasChip BoardID="9" Name="PSM2-Dallas" />
</Config>

<?xml version="1.0" encoding="utf-8"?>
<Config Version="3">
   <Robot Name="PSM1" NumOfActuator="7" NumOfJoint="7" SN="32174">
      <Actuator ActuatorID="0" AxisID="0" BoardID="6" Type="Revolute">
         <Drive>
            <AmpsToBits Offset="32940" Scale="-5242.88"/>
            <BitsToFeedbackAmps Offset="6.25" Scale="-0.000190738"/>
            <NmToAmps Scale="0.404089"/>
            <MaxCurrent Unit="A" Value="1.340"/>
         </Drive>
         <Encoder>
            <BitsToPosSI Scale="-0.00044248"/>
            <BitsToDeltaPosSI Offset="0" Scale="-1359.29"/>
            <BitsToDeltaT Offset="0" Scale="-1.000"/>
            <CountsPerTurn Value="14400"/>
         </Encoder>
         <AnalogIn>
            <BitsToVolts Offset="0" Scale="6.86646e-05"/>
            <VoltsToPosSI Offset="100.651496" Scale="-44.769791"/>
         </AnalogIn>
      </Actuator>
      <Actuator ActuatorID="1" AxisID="1" BoardID="6" Type="Revolute">
         <Drive>
            <AmpsToBits Offset="32863" Scale="-5242.88"/>
            <BitsToFeedbackAmps Offset="6.25" Scale="-0.000190738"/>
            <NmToAmps Scale="0.404089"/>
            <MaxCurrent Unit="A" Value="1.340"/>
         </Drive>
         <Encoder>
            <BitsToPosSI Scale="-0.00044248"/>
            <BitsToDeltaPosSI Offset="0" Scale="-1359.29"/>
            <BitsToDeltaT Offset="0" Scale="-1.000"/>
            <CountsPerTurn Value="14400"/>
         </Encoder>
         <AnalogIn>
            <BitsToVolts Offset="0" Scale="6.86646e-05"/>
            <VoltsToPosSI Offset="64.887470" Scale="-29.314057"/>
         </AnalogIn>
      </Actuator>
      <Actuator ActuatorID="2" AxisID="2" BoardID="6" Type="Prismatic">
         <Drive>
            <AmpsToBits Offset="32783" Scale="5242.88"/>
            <BitsToFeedbackAmps Offset="-6.25" Scale="0.000190738"/>
            <NmToAmps Scale="0.067828"/>
            <MaxCurrent Unit="A" Value="0.670"/>
         </Drive>
         <Encoder>
            <BitsToPosSI Scale="0.00129629"/>
            <BitsToDeltaPosSI Offset="0" Scale="3982.21"/>
            <BitsToDeltaT Offset="0" Scale="-1.000"/>
            <CountsPerTurn Value="14400"/>
         </Encoder>
         <AnalogIn>
            <BitsToVolts Offset="0" Scale="6.86646e-05"/>
            <VoltsToPosSI Offset="-17.501008" Scale="59.427524"/>
         </AnalogIn>
      </Actuator>
      <Actuator ActuatorID="3" AxisID="3" BoardID="6" Type="Revolute">
         <Drive>
            <AmpsToBits Offset="32907" Scale="-5242.88"/>
            <BitsToFeedbackAmps Offset="6.25" Scale="-0.000190738"/>
            <NmToAmps Scale="1.949705"/>
            <MaxCurrent Unit="A" Value="0.670"/>
         </Drive>
         <Encoder>
            <BitsToPosSI Scale="-0.00768574"/>
            <BitsToDeltaPosSI Offset="0" Scale="-23610.59"/>
            <BitsToDeltaT Offset="0" Scale="-1.000"/>
            <CountsPerTurn Value="4000"/>
         </Encoder>
         <AnalogIn>
            <BitsToVolts Offset="0" Scale="6.86646e-05"/>
            <VoltsToPosSI Offset="177.175739" Scale="-80.110521"/>
         </AnalogIn>
      </Actuator>
      <Actuator ActuatorID="4" AxisID="0" BoardID="7" Type="Revolute">
         <Drive>
            <AmpsToBits Offset="32872" Scale="-5242.88"/>
            <BitsToFeedbackAmps Offset="6.25" Scale="-0.000190738"/>
            <NmToAmps Scale="1.949705"/>
            <MaxCurrent Unit="A" Value="0.670"/>
         </Drive>
         <Encoder>
            <BitsToPosSI Scale="-0.00768574"/>
            <BitsToDeltaPosSI Offset="0" Scale="-23610.59"/>
            <BitsToDeltaT Offset="0" Scale="-1.000"/>
            <CountsPerTurn Value="4000"/>
         </Encoder>
         <AnalogIn>
            <BitsToVolts Offset="0" Scale="6.86646e-05"/>
            <VoltsToPosSI Offset="174.528674" Scale="-77.977509"/>
         </AnalogIn>
      </Actuator>
      <Actuator ActuatorID="5" AxisID="1" BoardID="7" Type="Revolute">
         <Drive>
            <AmpsToBits Offset="32812" Scale="5242.88"/>
            <BitsToFeedbackAmps Offset="-6.25" Scale="0.000190738"/>
            <NmToAmps Scale="1.949705"/>
            <MaxCurrent Unit="A" Value="0.670"/>
         </Drive>
         <Encoder>
            <BitsToPosSI Scale="0.00768574"/>
            <BitsToDeltaPosSI Offset="0" Scale="23610.59"/>
            <BitsToDeltaT Offset="0" Scale="-1.000"/>
            <CountsPerTurn Value="4000"/>
         </Encoder>
         <AnalogIn>
            <BitsToVolts Offset="0" Scale="6.86646e-05"/>
            <VoltsToPosSI Offset="174.173440" Scale="-78.697205"/>
         </AnalogIn>
      </Actuator>
      <Actuator ActuatorID="6" AxisID="2" BoardID="7" Type="Revolute">
         <Drive>
            <AmpsToBits Offset="32872" Scale="5242.88"/>
            <BitsToFeedbackAmps Offset="-6.25" Scale="0.000190738"/>
            <NmToAmps Scale="1.949705"/>
            <MaxCurrent Unit="A" Value="0.670"/>
         </Drive>
         <Encoder>
            <BitsToPosSI Scale="0.00768574"/>
            <BitsToDeltaPosSI Offset="0" Scale="23610.59"/>
            <BitsToDeltaT Offset="0" Scale="-1.000"/>
            <CountsPerTurn Value="4000"/>
         </Encoder>
         <AnalogIn>
            <BitsToVolts Offset="0" Scale="6.86646e-05"/>
            <VoltsToPosSI Offset="175.204764" Scale="-78.420800"/>
         </AnalogIn>
      </Actuator>
            <Potentiometers Position="Actuators">
         <Tolerance Axis="0" Distance="5.00" Latency="0.201" Unit="deg"/>
         <Tolerance Axis="1" Distance="5.00" Latency="0.201" Unit="deg"/>
         <Tolerance Axis="2" Distance="5000.00" Latency="0.801" Unit="mm"/>
         <Tolerance Axis="3" Distance="100.00" Latency="0.801" Unit="deg"/>
         <Tolerance Axis="4" Distance="20.00" Latency="0.201" Unit="deg"/>
         <Tolerance Axis="5" Distance="20.00" Latency="0.201" Unit="deg"/>
         <Tolerance Axis="6" Distance="20.00" Latency="0.201" Unit="deg"/>
      </Potentiometers>
   </Robot><!--Digital Input Configuration-->
   <DigitalIn BitID="0" BoardID="6" Debounce="0.2" Name="PSM1-SUJClutch" Pressed="1" Trigger="all"/>
   <DigitalIn BitID="2" BoardID="6" Debounce="0.2" Name="PSM1-ManipClutch" Pressed="1" Trigger="all"/>
   <DigitalIn BitID="7" BoardID="7" Debounce="1.5" Name="PSM1-Tool" Pressed="1" Trigger="all"/>
   <DigitalIn BitID="10" BoardID="7" Debounce="1.5" Name="PSM1-Adapter" Pressed="1" Trigger="all"/>
</Config>

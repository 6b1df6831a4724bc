<?xml version="1.0"?>
<Config Version="5">
   <Robot Name="PSM3" HardwareVersion="QLA1" NumOfActuator="7" NumOfJoint="7" SN="28007">
      <Actuator ActuatorID="0" AxisID="0" BoardID="2" Type="Revolute">
         <Drive>
            <AmpsToBits Offset="32840" Scale="-5242.88"/>
            <BitsToFeedbackAmps Offset="6.256565" Scale="-0.000190738"/>
            <NmToAmps Scale="0.404089"/>
            <MaxCurrent Unit="A" Value="1.340"/>
         </Drive>
         <Encoder VelocitySource="FIRMWARE">
            <BitsToPosSI Scale="-0.00044248" Unit="deg"/>
         </Encoder>
         <AnalogIn>
            <BitsToVolts Offset="0" Scale="6.86646e-05"/>
            <VoltsToPosSI Offset="99.177447" Scale="-43.75232583150945" Unit="deg"/>
         </AnalogIn>
      </Actuator>
      <Actuator ActuatorID="1" AxisID="1" BoardID="2" Type="Revolute">
         <Drive>
            <AmpsToBits Offset="32897" Scale="-5242.88"/>
            <BitsToFeedbackAmps Offset="6.256145" Scale="-0.000190738"/>
            <NmToAmps Scale="0.404089"/>
            <MaxCurrent Unit="A" Value="1.340"/>
         </Drive>
         <Encoder VelocitySource="FIRMWARE">
            <BitsToPosSI Scale="-0.00044248" Unit="deg"/>
         </Encoder>
         <AnalogIn>
            <BitsToVolts Offset="0" Scale="6.86646e-05"/>
            <VoltsToPosSI Offset="65.128284" Scale="-28.6926634871479" Unit="deg"/>
         </AnalogIn>
      </Actuator>
      <Actuator ActuatorID="2" AxisID="2" BoardID="2" Type="Prismatic">
         <Drive>
            <AmpsToBits Offset="32740" Scale="5242.88"/>
            <BitsToFeedbackAmps Offset="-6.242916" Scale="0.000190738"/>
            <NmToAmps Scale="0.067828"/>
            <MaxCurrent Unit="A" Value="0.670"/>
         </Drive>
         <Encoder VelocitySource="FIRMWARE">
            <BitsToPosSI Scale="0.00129629" Unit="mm"/>
         </Encoder>
         <AnalogIn>
            <BitsToVolts Offset="0" Scale="6.86646e-05"/>
            <VoltsToPosSI Offset="-12.413006999999999" Scale="58.74674615338801" Unit="mm"/>
         </AnalogIn>
      </Actuator>
      <Actuator ActuatorID="3" AxisID="3" BoardID="2" Type="Revolute">
         <Drive>
            <AmpsToBits Offset="32801" Scale="-5242.88"/>
            <BitsToFeedbackAmps Offset="6.228728" Scale="-0.000190738"/>
            <NmToAmps Scale="1.949705"/>
            <MaxCurrent Unit="A" Value="0.670"/>
         </Drive>
         <Encoder VelocitySource="FIRMWARE">
            <BitsToPosSI Scale="-0.00768574" Unit="deg"/>
         </Encoder>
         <AnalogIn>
            <BitsToVolts Offset="0" Scale="6.86646e-05"/>
            <VoltsToPosSI Offset="179.12862518995072" Scale="-78.4452251480944" Unit="deg"/>
         </AnalogIn>
      </Actuator>
      <Actuator ActuatorID="4" AxisID="0" BoardID="3" Type="Revolute">
         <Drive>
            <AmpsToBits Offset="32786" Scale="-5242.88"/>
            <BitsToFeedbackAmps Offset="6.253001" Scale="-0.000190738"/>
            <NmToAmps Scale="1.949705"/>
            <MaxCurrent Unit="A" Value="0.670"/>
         </Drive>
         <Encoder VelocitySource="FIRMWARE">
            <BitsToPosSI Scale="-0.00768574" Unit="deg"/>
         </Encoder>
         <AnalogIn>
            <BitsToVolts Offset="0" Scale="6.86646e-05"/>
            <VoltsToPosSI Offset="178.31820807819346" Scale="-78.59532837994325" Unit="deg"/>
         </AnalogIn>
      </Actuator>
      <Actuator ActuatorID="5" AxisID="1" BoardID="3" Type="Revolute">
         <Drive>
            <AmpsToBits Offset="32893" Scale="5242.88"/>
            <BitsToFeedbackAmps Offset="-6.244287" Scale="0.000190738"/>
            <NmToAmps Scale="1.949705"/>
            <MaxCurrent Unit="A" Value="0.670"/>
         </Drive>
         <Encoder VelocitySource="FIRMWARE">
            <BitsToPosSI Scale="0.00768574" Unit="deg"/>
         </Encoder>
         <AnalogIn>
            <BitsToVolts Offset="0" Scale="6.86646e-05"/>
            <VoltsToPosSI Offset="175.71731396498686" Scale="-79.28745372464628" Unit="deg"/>
         </AnalogIn>
      </Actuator>
      <Actuator ActuatorID="6" AxisID="2" BoardID="3" Type="Revolute">
         <Drive>
            <AmpsToBits Offset="32891" Scale="5242.88"/>
            <BitsToFeedbackAmps Offset="-6.248786" Scale="0.000190738"/>
            <NmToAmps Scale="1.949705"/>
            <MaxCurrent Unit="A" Value="0.670"/>
         </Drive>
         <Encoder VelocitySource="FIRMWARE">
            <BitsToPosSI Scale="0.00768574" Unit="deg"/>
         </Encoder>
         <AnalogIn>
            <BitsToVolts Offset="0" Scale="6.86646e-05"/>
            <VoltsToPosSI Offset="177.20400852380342" Scale="-78.81892048953073" Unit="deg"/>
         </AnalogIn>
      </Actuator>
      <Potentiometers Position="Actuators">
	<Tolerance Axis="0" Distance="5.0" Latency="0.01" Unit="deg"/>
	<Tolerance Axis="1" Distance="5.0" Latency="0.01" Unit="deg"/>
	<Tolerance Axis="2" Distance="5.0" Latency="0.01" Unit="mm"/>
	<Tolerance Axis="3" Distance="10.0" Latency="0.01" Unit="deg"/>
	<Tolerance Axis="4" Distance="10.0" Latency="0.01" Unit="deg"/>
	<Tolerance Axis="5" Distance="10.0" Latency="0.01" Unit="deg"/>
	<Tolerance Axis="6" Distance="10.0" Latency="0.01" Unit="deg"/>
      </Potentiometers>
   </Robot>
   <DigitalIn BitID="0" BoardID="2" Debounce="0.2" Name="PSM3-SUJClutch" Pressed="1" Trigger="all"/>
   <DigitalIn BitID="2" BoardID="2" Debounce="0.2" Name="PSM3-ManipClutch" Pressed="1" Trigger="all"/>
   <DigitalIn BitID="7" BoardID="3" Debounce="1.5" Name="PSM3-Tool" Pressed="1" Trigger="all"/>
   <DigitalIn BitID="10" BoardID="3" Debounce="1.5" Name="PSM3-Adapter" Pressed="1" Trigger="all"/>
   <DallasChip BoardID="3" Name="PSM3-Dallas"/>
</Config>

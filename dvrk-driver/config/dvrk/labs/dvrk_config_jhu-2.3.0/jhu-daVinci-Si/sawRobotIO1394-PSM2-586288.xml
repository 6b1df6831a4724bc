<?xml version='1.0' encoding='us-ascii'?>
<Config Version="5">
  <Robot Name="PSM2" HardwareVersion="dRA1" NumOfActuator="7" NumOfJoint="7" SN="586288">
    <Actuator ActuatorID="0" AxisID="0" BoardID="8" Type="Revolute">
      <Drive>
        <AmpsToBits Offset="32768" Scale="-4800.0000" />
        <BitsToFeedbackAmps Offset="6.8267" Scale="-0.000208333" />
        <NmToAmps Scale="0.1990050547" />
        <MaxCurrent Unit="A" Value="3.400" />
      </Drive>
      <Encoder VelocitySource="SOFTWARE">
        <BitsToPosSI Scale="0.000052734396094" Unit="deg" />
        <PositionLimitsSoft Lower="-170.0" Upper="170.0" Unit="deg" />
      </Encoder>
      <AnalogBrake AxisID="7" BoardID="8">
        <AmpsToBits Offset="32768" Scale="16000.0" />
        <BitsToFeedbackAmps Offset="-2.048" Scale="6.25e-05" />
        <MaxCurrent Unit="A" Value="0.2" />
        <ReleaseCurrent Unit="A" Value="0.15" />
        <ReleaseTime Unit="s" Value="0.5" />
        <ReleasedCurrent Unit="A" Value="0.08" />
        <EngagedCurrent Unit="A" Value="0.0" />
      </AnalogBrake>
    </Actuator>
    <Actuator ActuatorID="1" AxisID="1" BoardID="8" Type="Revolute">
      <Drive>
        <AmpsToBits Offset="32768" Scale="4800.0000" />
        <BitsToFeedbackAmps Offset="-6.8267" Scale=" 0.000208333" />
        <NmToAmps Scale="0.1951029168" />
        <MaxCurrent Unit="A" Value="3.400" />
      </Drive>
      <Encoder VelocitySource="SOFTWARE">
        <BitsToPosSI Scale="-0.000051700367647" Unit="deg" />
        <PositionLimitsSoft Lower="-73.0" Upper="75.0" Unit="deg" />
      </Encoder>
      <AnalogBrake AxisID="8" BoardID="8">
        <AmpsToBits Offset="32768" Scale="16000.0" />
        <BitsToFeedbackAmps Offset="-2.048" Scale="6.25e-05" />
        <MaxCurrent Unit="A" Value="0.2" />
        <ReleaseCurrent Unit="A" Value="0.15" />
        <ReleaseTime Unit="s" Value="0.5" />
        <ReleasedCurrent Unit="A" Value="0.08" />
        <EngagedCurrent Unit="A" Value="0.0" />
      </AnalogBrake>
    </Actuator>
    <Actuator ActuatorID="2" AxisID="2" BoardID="8" Type="Prismatic">
      <Drive>
        <AmpsToBits Offset="32768" Scale="16000.0000" />
        <BitsToFeedbackAmps Offset="-2.0480" Scale=" 0.000062500" />
        <NmToAmps Scale="0.0268907310" />
        <MaxCurrent Unit="A" Value="1.100" />
      </Drive>
      <Encoder VelocitySource="SOFTWARE">
        <BitsToPosSI Scale="-0.000130098829083" Unit="mm" />
        <PositionLimitsSoft Lower="0.0" Upper="290.0" Unit="mm" />
      </Encoder>
      <AnalogBrake AxisID="9" BoardID="8">
        <AmpsToBits Offset="-32768" Scale="16000.0" />
        <BitsToFeedbackAmps Offset="-2.048" Scale="6.25e-05" />
        <MaxCurrent Unit="A" Value="0.3" />
        <ReleaseCurrent Unit="A" Value="-0.25" />
        <ReleaseTime Unit="s" Value="0.5" />
        <ReleasedCurrent Unit="A" Value="-0.25" />
        <EngagedCurrent Unit="A" Value="0.0" />
      </AnalogBrake>
    </Actuator>
    <Actuator ActuatorID="3" AxisID="3" BoardID="8" Type="Revolute">
      <Drive>
        <AmpsToBits Offset="32768" Scale="16000.0000" />
        <BitsToFeedbackAmps Offset="-2.0480" Scale=" 0.000062500" />
        <NmToAmps Scale="1.8804043998" />
        <MaxCurrent Unit="A" Value="1.100" />
      </Drive>
      <Encoder VelocitySource="FIRMWARE">
        <BitsToPosSI Scale="-0.006515601245204" Unit="deg" />
        <PositionLimitsSoft Lower="-172.0" Upper="172.0" Unit="deg" />
      </Encoder>
    </Actuator>
    <Actuator ActuatorID="4" AxisID="4" BoardID="8" Type="Revolute">
      <Drive>
        <AmpsToBits Offset="32768" Scale="16000.0000" />
        <BitsToFeedbackAmps Offset="-2.0480" Scale=" 0.000062500" />
        <NmToAmps Scale="1.8804043998" />
        <MaxCurrent Unit="A" Value="1.100" />
      </Drive>
      <Encoder VelocitySource="FIRMWARE">
        <BitsToPosSI Scale="-0.006515601245204" Unit="deg" />
        <PositionLimitsSoft Lower="-172.0" Upper="172.0" Unit="deg" />
      </Encoder>
    </Actuator>
    <Actuator ActuatorID="5" AxisID="5" BoardID="8" Type="Revolute">
      <Drive>
        <AmpsToBits Offset="32768" Scale="-16000.0000" />
        <BitsToFeedbackAmps Offset="2.0480" Scale="-0.000062500" />
        <NmToAmps Scale="1.8804043998" />
        <MaxCurrent Unit="A" Value="1.100" />
      </Drive>
      <Encoder VelocitySource="FIRMWARE">
        <BitsToPosSI Scale="0.006515601245204" Unit="deg" />
        <PositionLimitsSoft Lower="-172.0" Upper="172.0" Unit="deg" />
      </Encoder>
    </Actuator>
    <Actuator ActuatorID="6" AxisID="6" BoardID="8" Type="Revolute">
      <Drive>
        <AmpsToBits Offset="32768" Scale="-16000.0000" />
        <BitsToFeedbackAmps Offset="2.0480" Scale="-0.000062500" />
        <NmToAmps Scale="1.8804043998" />
        <MaxCurrent Unit="A" Value="1.100" />
      </Drive>
      <Encoder VelocitySource="FIRMWARE">
        <BitsToPosSI Scale="0.006515601245204" Unit="deg" />
        <PositionLimitsSoft Lower="-172.0" Upper="172.0" Unit="deg" />
      </Encoder>
    </Actuator>
    <Potentiometers LookupTable="sawRobotIO1394-PSM2-586288-PotentiometerLookupTable.json">
      <Tolerance Axis="0" Distance="1.0" Latency="0.01" Unit="deg" />
      <Tolerance Axis="1" Distance="1.0" Latency="0.01" Unit="deg" />
      <Tolerance Axis="2" Distance="2.0" Latency="0.01" Unit="mm" />
      <Tolerance Axis="3" Distance="3.0" Latency="0.01" Unit="deg" />
      <Tolerance Axis="4" Distance="3.0" Latency="0.01" Unit="deg" />
      <Tolerance Axis="5" Distance="3.0" Latency="0.01" Unit="deg" />
      <Tolerance Axis="6" Distance="3.0" Latency="0.01" Unit="deg" />
    </Potentiometers>
  </Robot>
  <DallasChip BoardID="8" Name="PSM2-Dallas" />
  <DigitalIn BitID="1" BoardID="8" Debounce="0.01" Name="PSM2-SUJClutch2" Pressed="0" Trigger="all" />
  <DigitalIn BitID="4" BoardID="8" Debounce="0.01" Name="PSM2-SUJClutch" Pressed="0" Trigger="all" />
  <DigitalIn BitID="9" BoardID="8" Debounce="1.5" Name="PSM2-Tool" Pressed="0" Trigger="all" />
  <DigitalIn BitID="10" BoardID="8" Debounce="1.6" Name="PSM2-Adapter" Pressed="0" Trigger="all" />
  <DigitalIn BitID="13" BoardID="8" Debounce="0.01" Name="PSM2-ManipClutch" Pressed="0" Trigger="all" />
  <DigitalOut BitID="0" BoardID="8" Name="PSM2-SUJBrake" />
</Config>
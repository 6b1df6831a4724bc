<?xml version="1.0" encoding="utf-8"?>
<Config Version="5">
   <DigitalIn BitID="0"  BoardID="6" Debounce="0" Name="MTML-D0-00" Pressed="0" Trigger="all"/>
   <DigitalIn BitID="1"  BoardID="6" Debounce="0" Name="MTML-D0-01" Pressed="0" Trigger="all"/>
   <DigitalIn BitID="2"  BoardID="6" Debounce="0" Name="MTML-D0-02" Pressed="0" Trigger="all"/>
   <DigitalIn BitID="3"  BoardID="6" Debounce="0" Name="MTML-D0-03" Pressed="0" Trigger="all"/>
   <DigitalIn BitID="4"  BoardID="6" Debounce="0" Name="MTML-D0-04" Pressed="0" Trigger="all"/>
   <DigitalIn BitID="5"  BoardID="6" Debounce="0" Name="MTML-D0-05" Pressed="0" Trigger="all"/>
   <DigitalIn BitID="6"  BoardID="6" Debounce="0" Name="MTML-D0-06" Pressed="0" Trigger="all"/>
   <DigitalIn BitID="7"  BoardID="6" Debounce="0" Name="MTML-D0-07" Pressed="0" Trigger="all"/>
   <DigitalIn BitID="8"  BoardID="6" Debounce="0" Name="MTML-D0-08" Pressed="0" Trigger="all"/>
   <DigitalIn BitID="9"  BoardID="6" Debounce="0" Name="MTML-D0-09" Pressed="0" Trigger="all"/>
   <DigitalIn BitID="10" BoardID="6" Debounce="0" Name="MTML-D0-10" Pressed="0" Trigger="all"/>
   <DigitalIn BitID="11" BoardID="6" Debounce="0" Name="MTML-D0-11" Pressed="0" Trigger="all"/>
   <DigitalIn BitID="12" BoardID="6" Debounce="0" Name="MTML-D0-12" Pressed="0" Trigger="all"/>
   <DigitalIn BitID="13" BoardID="6" Debounce="0" Name="MTML-D0-13" Pressed="0" Trigger="all"/>
   <DigitalIn BitID="14" BoardID="6" Debounce="0" Name="MTML-D0-14" Pressed="0" Trigger="all"/>
   <DigitalIn BitID="15" BoardID="6" Debounce="0" Name="MTML-D0-15" Pressed="0" Trigger="all"/>
   <DigitalIn BitID="16" BoardID="6" Debounce="0" Name="MTML-D0-16" Pressed="0" Trigger="all"/>
   <DigitalIn BitID="17" BoardID="6" Debounce="0" Name="MTML-D0-17" Pressed="0" Trigger="all"/>
   <DigitalIn BitID="18" BoardID="6" Debounce="0" Name="MTML-D0-18" Pressed="0" Trigger="all"/>
   <DigitalIn BitID="19" BoardID="6" Debounce="0" Name="MTML-D0-19" Pressed="0" Trigger="all"/>
   <DigitalIn BitID="20" BoardID="6" Debounce="0" Name="MTML-D0-20" Pressed="0" Trigger="all"/>
   <DigitalIn BitID="21" BoardID="6" Debounce="0" Name="MTML-D0-21" Pressed="0" Trigger="all"/>
</Config>
